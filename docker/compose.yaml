# robotd on its simulated default. Start from the repository root or from docker/:
#   ROBOTD_TOKEN=$(openssl rand -hex 16) docker compose -f docker/compose.yaml up --build
# Untested here (no Docker engine on this machine): docker/README.md.
services:
  robotd:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: robotd:latest
    environment:
      ROBOTD_TOKEN: ${ROBOTD_TOKEN:-}
    ports:
      - "127.0.0.1:8080:8080"
    stop_signal: SIGTERM
    stop_grace_period: 10s
    restart: unless-stopped
