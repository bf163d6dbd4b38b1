# railwim service image. Build from the repository root:
#   docker build -f docker/Dockerfile -t railwim .
#   docker run -p 8080:8080 -v railwim-data:/data -e RAILWIM_API_KEYS='write:KEY,read:KEY2' railwim
# The database lives in the /data volume; the server listens on 0.0.0.0:8080 inside, and so
# refuses to start without API keys: give RAILWIM_API_KEYS (scope:key or scope:sha256:HEX,
# comma-separated) or RAILWIM_API_KEYS_FILE (a mounted file, one `scope key` per line).
# /health stays open, so the HEALTHCHECK below needs no key.
#
# ci/container.sh builds and runs the runtime stage without a registry (docs/deploy.md, "The
# container, built and run"): RUNTIME_BASE names a local Debian trixie base, and the `build`
# stage's output is handed in as a build context of the same name (`--build-context build=DIR`,
# DIR/out/railwim a host-built binary), so only the runtime stage below is built.
ARG RUNTIME_BASE=debian:trixie-slim

# ---- build -------------------------------------------------------------------------------------
FROM rust:1.95-slim-trixie AS build
WORKDIR /src

# Dependency layer: the manifests with stub sources, so that editing the sources rebuilds only
# railwim's crates and not the few hundred under them. Cargo refuses a manifest whose declared
# targets have no file, so each crate gets a stub lib.rs and each [[bench]] a stub; they stay for
# the real build below, which compiles only the binary (ci/container.sh checks that this covers
# the workspace's crates and Cargo.toml's benches).
COPY Cargo.toml Cargo.lock ./
COPY crates/model/Cargo.toml crates/model/
COPY crates/wim/Cargo.toml crates/wim/
COPY crates/plot/Cargo.toml crates/plot/
COPY crates/service/Cargo.toml crates/service/
RUN mkdir -p src benches \
 && echo 'fn main() {}' > src/main.rs \
 && touch src/lib.rs \
 && for c in model wim plot service; do mkdir -p "crates/$c/src" && touch "crates/$c/src/lib.rs"; done \
 && for t in benches/engine benches/service benches/discrete benches/flats; do echo 'fn main() {}' > "$t.rs"; done \
 && cargo build --release --locked --bin railwim \
 && rm -rf src crates/*/src target/release/.fingerprint/railwim* target/release/deps/railwim* target/release/deps/librailwim*

# The real sources. The fingerprints of the stubs were removed above, so COPY's old mtimes cannot
# make cargo believe the stub build is current.
COPY src src
COPY crates crates
COPY migrations migrations
# The dashboard's page and compiled script, included in the binary (docs/dashboard.md).
COPY web/static web/static
RUN cargo build --release --locked --bin railwim \
 && install -D -m 0755 target/release/railwim /out/railwim

# ---- runtime -----------------------------------------------------------------------------------
FROM ${RUNTIME_BASE} AS runtime

# A fixed, unprivileged user that owns the database volume.
RUN useradd --system --uid 10001 --user-group --home-dir /data --no-create-home --shell /usr/sbin/nologin railwim \
 && mkdir -p /data \
 && chown railwim:railwim /data

COPY --from=build /out/railwim /usr/local/bin/railwim

USER 10001:10001
WORKDIR /data
VOLUME ["/data"]
EXPOSE 8080
ENV RUST_LOG=info

# The slim image has no curl: bash's /dev/tcp sends the request and grep checks the status line.
HEALTHCHECK --interval=30s --timeout=5s --start-period=10s --retries=3 \
  CMD ["bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/8080 && printf 'GET /health HTTP/1.0\\r\\nHost: localhost\\r\\n\\r\\n' >&3 && head -n 1 <&3 | grep -q ' 200 '"]

# railwim handles SIGTERM itself (graceful shutdown: running calibrations finish or are
# re-queued), so it can be PID 1 without an init.
STOPSIGNAL SIGTERM
ENTRYPOINT ["railwim"]
CMD ["serve", "--db", "sqlite:///data/railwim.db", "--addr", "0.0.0.0:8080"]
