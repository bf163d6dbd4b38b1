# RAILWIM_API_KEYS='write:<a long random key>,read:<another>' docker compose -f docker/compose.yaml up --build
# The API on http://127.0.0.1:8080 (docs at /docs); the database in the railwim-data volume.
# The server listens on 0.0.0.0 inside the container, so it refuses to start without API keys
# (docs/service.md, "Access"): pass them from the environment as above (scope:key or
# scope:sha256:HEX, comma-separated), or mount a file and set RAILWIM_API_KEYS_FILE.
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
      # Required: compose stops here with a message if it is unset or empty.
      RAILWIM_API_KEYS: ${RAILWIM_API_KEYS:?set RAILWIM_API_KEYS to write:KEY[,read:KEY] (see docs/service.md)}
      RAILWIM_MAX_QUEUED: ${RAILWIM_MAX_QUEUED:-100}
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
