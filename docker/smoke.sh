#!/usr/bin/env bash
# Container smoke test without a Docker engine: builds a statically linked railwim, puts it in a
# FROM scratch image with podman, runs it, and checks /health through the published port, then
# that SIGTERM (`podman stop`) ends it cleanly (exit 0). The container listens on 0.0.0.0, so it is
# given an API key (it refuses to start without one); /health needs none.
#
#   docker/smoke.sh            # needs podman and runc (Debian: apt-get install podman runc)
#
# Why these flags (docs/service.md): on these machines crun cannot set rlimits
# under hybrid cgroups, so podman runs with `--runtime runc` and explicit `--ulimit`s; the musl
# target is not installable, so the binary is glibc linked statically (+crt-static), built for an
# explicit --target so that build scripts and proc macros stay dynamic.
set -euo pipefail

cd "$(dirname "$0")/.."
PORT="${SMOKE_PORT:-18089}"
IMAGE="localhost/railwim-smoke:latest"
NAME="railwim-smoke-$$"
TARGET="x86_64-unknown-linux-gnu"
PODMAN=(podman --runtime runc)
# The container listens on 0.0.0.0, so it needs an API key: a throw-away one.
KEY="smoke-$$-$RANDOM-0123456789abcdef"

say() { printf 'smoke: %s\n' "$*" >&2; }

ctx="$(mktemp -d)"
cleanup() {
  "${PODMAN[@]}" rm -f "$NAME" >/dev/null 2>&1 || true
  "${PODMAN[@]}" rmi -f "$IMAGE" >/dev/null 2>&1 || true
  rm -rf "$ctx"
}
trap cleanup EXIT

say "building a static binary (target $TARGET)"
RUSTFLAGS="-C target-feature=+crt-static" cargo build --release --locked --target "$TARGET" --bin railwim
bin="target/$TARGET/release/railwim"
# ldd lists shared libraries as "lib => path"; a static binary (even static-pie) has none.
if ldd "$bin" 2>&1 | grep -q '=>'; then
  say "$bin is dynamically linked: a FROM scratch image cannot run it"
  ldd "$bin" >&2
  exit 1
fi

cp "$bin" "$ctx/railwim"
cat >"$ctx/Containerfile" <<'EOF'
FROM scratch
COPY railwim /railwim
USER 10001:10001
EXPOSE 8080
ENTRYPOINT ["/railwim"]
CMD ["serve", "--db", "sqlite:///data/railwim.db", "--addr", "0.0.0.0:8080", "--workers", "1"]
EOF

say "building image $IMAGE"
"${PODMAN[@]}" build --quiet -t "$IMAGE" -f "$ctx/Containerfile" "$ctx" >/dev/null

say "running it on 127.0.0.1:$PORT"
# scratch has no /data: a tmpfs writable by the unprivileged user holds the database.
"${PODMAN[@]}" run -d --name "$NAME" \
  --ulimit nofile=1024:1024 --ulimit nproc=1024:1024 \
  --mount type=tmpfs,destination=/data,tmpfs-mode=1777 \
  -e RAILWIM_API_KEYS="write:$KEY" \
  -p "127.0.0.1:$PORT:8080" "$IMAGE" >/dev/null

# GET PATH [KEY] with bash's /dev/tcp (no curl needed); prints the response.
get_path() {
  exec 3<>"/dev/tcp/127.0.0.1/$PORT" || return 1
  if [[ -n "${2:-}" ]]; then
    printf 'GET %s HTTP/1.0\r\nHost: localhost\r\nAuthorization: Bearer %s\r\n\r\n' "$1" "$2" >&3
  else
    printf 'GET %s HTTP/1.0\r\nHost: localhost\r\n\r\n' "$1" >&3
  fi
  timeout 5 cat <&3
  exec 3<&-
}
get_health() { get_path /health; }

ok=""
for _ in $(seq 1 60); do
  if resp="$(get_health 2>/dev/null)" && grep -q '^HTTP/1.[01] 200' <<<"$resp" && grep -q '"status":"ok"' <<<"$resp"; then
    ok=1
    break
  fi
  sleep 0.5
done
if [[ -z "$ok" ]]; then
  say "no healthy answer from the container; its log:"
  "${PODMAN[@]}" logs "$NAME" >&2 || true
  exit 1
fi
say "healthy: $(tail -n 1 <<<"$resp")"

# /health is open; the API asks for the key.
resp="$(get_path /v1/track-classes || true)"
if ! grep -q '^HTTP/1.[01] 401' <<<"$resp"; then
  say "GET /v1/track-classes without a key was not refused with 401"
  exit 1
fi
resp="$(get_path /v1/track-classes "$KEY" || true)"
if ! grep -q '^HTTP/1.[01] 200' <<<"$resp"; then
  say "GET /v1/track-classes with the key was not answered 200"
  exit 1
fi
say "API key required beyond /health: ok"

say "stopping it with SIGTERM"
"${PODMAN[@]}" stop -t 15 "$NAME" >/dev/null
code="$("${PODMAN[@]}" inspect --format '{{.State.ExitCode}}' "$NAME")"
if [[ "$code" != "0" ]]; then
  say "exit code $code after SIGTERM; its log:"
  "${PODMAN[@]}" logs "$NAME" >&2 || true
  exit 1
fi
say "clean exit after SIGTERM: ok"
