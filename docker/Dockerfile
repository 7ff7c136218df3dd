# syntax=docker/dockerfile:1
# robotd image: build stage (Debian 12 + scripts/setup's packages, scripts/build) and a slim
# runtime stage (only the shared libraries robotd links). Build from the repository root:
#   docker build -f docker/Dockerfile -t robotd .
# Untested: the machine this was written on has no Docker engine (docker/README.md).

# The source lives at /opt/robotd in the build stage because robotd compiles in two paths below
# PROJECT_SOURCE_DIR (server/daemon/CMakeLists.txt): ROBOTD_DEFAULT_DOC_ROOT = /opt/robotd/web and
# ROBOTD_OPENAPI_PATH = /opt/robotd/api/openapi.yaml. The runtime stage puts both files there.
ARG SRC=/opt/robotd

FROM debian:12 AS build
ARG SRC
# scripts/setup is the one list of build packages; it runs apt-get itself (root here, no sudo).
COPY scripts/setup /tmp/setup
RUN /tmp/setup && rm -rf /var/lib/apt/lists/* /tmp/setup
WORKDIR ${SRC}
COPY . .
# scripts/build: RelWithDebInfo into build/. ROBOT_JOBS: parallel jobs (default 2).
ARG ROBOT_JOBS=2
ENV ROBOT_JOBS=${ROBOT_JOBS}
RUN rm -rf build && ./scripts/build

FROM debian:12 AS runtime
ARG SRC
# robotd's NEEDED libraries (readelf -d): libopencv_{core,imgproc,imgcodecs}.so.406, libstdc++6,
# libgcc_s1, libc6/libm; dpkg -S maps them to these packages (libc6, libgcc-s1 and libstdc++6
# are in debian:12 already). ca-certificates is not needed: robotd makes no outgoing TLS calls.
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libopencv-core406 libopencv-imgproc406 libopencv-imgcodecs406 libstdc++6 libgcc-s1 \
 && rm -rf /var/lib/apt/lists/*
RUN useradd --system --uid 10001 --home-dir /nonexistent --shell /usr/sbin/nologin robotd
COPY --from=build ${SRC}/build/server/daemon/robotd /usr/local/bin/robotd
COPY --from=build ${SRC}/web ${SRC}/web
COPY --from=build ${SRC}/api/openapi.yaml ${SRC}/api/openapi.yaml
COPY docker/robotd.json /etc/robotd/robotd.json
USER robotd
EXPOSE 8080
# The token: set ROBOTD_TOKEN (docker run -e / compose). The variable overrides the config file's
# empty api.token; unset or empty, robotd generates one and prints it once on stdout.
ENV ROBOTD_TOKEN=
ENTRYPOINT ["/usr/local/bin/robotd", "--config", "/etc/robotd/robotd.json"]
