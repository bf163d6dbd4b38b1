# docker compose -f docker/compose.yaml up --build
# The API on http://127.0.0.1:8080 (docs at /docs); the database in the railwim-data volume.
services:
  railwim:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: railwim:latest
    ports:
      - "127.0.0.1:8080:8080"
    volumes:
      - railwim-data:/data
    environment:
      RUST_LOG: info
    # Above the service's 5 s shutdown grace, so running calibrations can finish or be re-queued
    # before the engine sends SIGKILL.
    stop_grace_period: 15s
    restart: unless-stopped
    read_only: true
    cap_drop:
      - ALL
    security_opt:
      - no-new-privileges:true

volumes:
  railwim-data:
