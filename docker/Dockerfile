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
# The runtime stage's packages: those holding the libraries robotd and dds_play link (readelf -d,
# ldd, dpkg -S), from this very build, so the two stages cannot disagree.
RUN ./scripts/runtime-packages build/server/daemon/robotd build/server/live/dds_play > /tmp/runtime-packages.txt \
 && cat /tmp/runtime-packages.txt

FROM debian:12 AS runtime
ARG SRC
# What robotd and dds_play link (scripts/runtime-packages, written by the build stage). On the
# build this was checked on (Debian 12, 2026-12-12): libatlas3-base (Ceres's LAPACK/BLAS),
# libc6, libcholmod3, libcxsparse3, libddsc0debian (Cyclone DDS), libgcc-s1, libgoogle-glog0v6,
# libopencv-{calib3d,contrib,core,features2d,imgcodecs,imgproc,video,videoio}406, libstdc++6.
# Ceres itself is linked statically (libceres-dev's libceres.a). apt brings their dependencies
# (e.g. ffmpeg/gstreamer for videoio, iceoryx for Cyclone). ca-certificates is not needed: robotd
# makes no outgoing TLS calls.
COPY --from=build /tmp/runtime-packages.txt /tmp/runtime-packages.txt
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive xargs -a /tmp/runtime-packages.txt apt-get install -y --no-install-recommends \
 && rm -rf /var/lib/apt/lists/* /tmp/runtime-packages.txt
RUN useradd --system --uid 10001 --home-dir /nonexistent --shell /usr/sbin/nologin robotd
COPY --from=build ${SRC}/build/server/daemon/robotd /usr/local/bin/robotd
# dds_play: a recorded dataset published as the RealSense driver's topics (docs/hardware.md).
COPY --from=build ${SRC}/build/server/live/dds_play /usr/local/bin/dds_play
COPY --from=build ${SRC}/web ${SRC}/web
COPY --from=build ${SRC}/api/openapi.yaml ${SRC}/api/openapi.yaml
COPY docker/robotd.json /etc/robotd/robotd.json
USER robotd
EXPOSE 8080
# The token: set ROBOTD_TOKEN (docker run -e / compose). The variable overrides the config file's
# empty api.token; unset or empty, robotd generates one and prints it once on stdout.
ENV ROBOTD_TOKEN=
ENTRYPOINT ["/usr/local/bin/robotd", "--config", "/etc/robotd/robotd.json"]
