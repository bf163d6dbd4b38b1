# The secrets are files in docker/secrets/ (ignored by git), mounted under /run/secrets; none is
# ever in the environment, the compose file or a command line (docs/deploy.md, "The container,
# built and run"). For the SQLite service, the API keys (one `scope key` line each,
# docs/service.md "Access"):
#   mkdir -p docker/secrets && (umask 077 && printf 'write %s\nread %s\n' \
#     "$(openssl rand -hex 24)" "$(openssl rand -hex 24)" >docker/secrets/railwim_api_keys)
#   chown 10001:10001 docker/secrets/railwim_api_keys     # the image's user must read it
#   docker compose -f docker/compose.yaml up --build
# The API on http://127.0.0.1:8080 (RAILWIM_PORT to change it; docs at /docs); the database in the
# railwim-data volume.
#
# PostgreSQL instead (docs/deploy.md): PostgreSQL and two railwim replicas sharing it, on
# http://127.0.0.1:8081 and :8082 (put your load balancer in front of both). One password, in two
# files: plain for the postgres image (POSTGRES_PASSWORD_FILE, read by its entrypoint as root), and
# a pgpass line for the replicas (PGPASSFILE; sqlx ignores a pgpass file that group or others may
# read, so it is 0600 and owned by the image's user):
#   (umask 077 && cd docker/secrets && openssl rand -hex 24 >postgres_password \
#     && printf '*:*:*:railwim:%s\n' "$(cat postgres_password)" >railwim_pgpass)
#   chown 10001:10001 docker/secrets/railwim_pgpass
#   docker compose -f docker/compose.yaml --profile postgres up --build railwim-pg-1 railwim-pg-2
# (without naming the services, `--profile postgres up` starts the SQLite service as well).
# The server listens on 0.0.0.0 inside the container, so it refuses to start without API keys
# (docs/service.md, "Access").
services:
  railwim:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: railwim:latest
    ports:
      - "127.0.0.1:${RAILWIM_PORT:-8080}:8080"
    volumes:
      - railwim-data:/data
    environment:
      RUST_LOG: info
      RAILWIM_API_KEYS_FILE: /run/secrets/railwim_api_keys
      RAILWIM_MAX_QUEUED: ${RAILWIM_MAX_QUEUED:-100}
    secrets:
      - railwim_api_keys
    # Above the service's 5 s shutdown grace, so running calibrations can finish or be re-queued
    # before the engine sends SIGKILL.
    stop_grace_period: 15s
    restart: unless-stopped
    # A read-only root: the database is in the volume, SQLite's temporary files in a tmpfs /tmp.
    read_only: true
    tmpfs:
      - /tmp
    cap_drop:
      - ALL
    security_opt:
      - no-new-privileges:true

  # --- the PostgreSQL profile: one database, two replicas ------------------------------------
  postgres:
    profiles: ["postgres"]
    image: postgres:15
    environment:
      POSTGRES_USER: railwim
      POSTGRES_DB: railwim
      POSTGRES_PASSWORD_FILE: /run/secrets/postgres_password
    secrets:
      - postgres_password
    volumes:
      - railwim-pg:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U railwim -d railwim"]
      interval: 5s
      timeout: 3s
      retries: 10
    restart: unless-stopped
    stop_grace_period: 30s

  railwim-pg-1: &replica
    profiles: ["postgres"]
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: railwim:latest
    # The image's HEALTHCHECK (GET /health, which also checks the store) marks a replica healthy.
    # No password in the URL: sqlx reads it from the pgpass file that PGPASSFILE names.
    command: ["serve", "--db", "postgres://railwim@postgres:5432/railwim", "--addr", "0.0.0.0:8080"]
    depends_on:
      postgres:
        condition: service_healthy
    ports:
      - "127.0.0.1:8081:8080"
    environment:
      RUST_LOG: info
      PGPASSFILE: /run/secrets/railwim_pgpass
      RAILWIM_API_KEYS_FILE: /run/secrets/railwim_api_keys
      RAILWIM_MAX_QUEUED: ${RAILWIM_MAX_QUEUED:-100}
    secrets:
      - railwim_pgpass
      - railwim_api_keys
    stop_grace_period: 15s
    restart: unless-stopped
    read_only: true
    tmpfs:
      - /tmp
    cap_drop:
      - ALL
    security_opt:
      - no-new-privileges:true

  railwim-pg-2:
    <<: *replica
    ports:
      - "127.0.0.1:8082:8080"

volumes:
  railwim-data:
  railwim-pg:

# Files, bind-mounted read-only at /run/secrets/<name> with the host file's owner and mode (compose
# without swarm ignores a secret's uid, gid and mode), so their owner is set on the host (above).
# RAILWIM_SECRETS names another directory of them.
secrets:
  railwim_api_keys:
    file: ${RAILWIM_SECRETS:-./secrets}/railwim_api_keys
  postgres_password:
    file: ${RAILWIM_SECRETS:-./secrets}/postgres_password
  railwim_pgpass:
    file: ${RAILWIM_SECRETS:-./secrets}/railwim_pgpass
