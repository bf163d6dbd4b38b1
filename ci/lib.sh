# shellcheck shell=bash disable=SC2034
# Shared helpers for the ci/*.sh scripts: a Python venv with pinned tools, a release build of the
# server, and a fresh server on a temp SQLite file and a free loopback port. Source it; do not run it.
# Environment (all optional):
#   RAILWIM_CI_VENV  venv to create or reuse (default /tmp/railwim-ci-venv, the one .ci/run makes)
#   RAILWIM_BIN      server binary to run (default: `cargo build --release --locked`, then target/release/railwim)
#   RAILWIM_CI_TMP   scratch directory (default: a new mktemp -d, removed on exit unless RAILWIM_CI_KEEP=1)

SCHEMATHESIS_VERSION=4.32.5
OPENAPI_PYTHON_CLIENT_VERSION=0.29.1

ci_log() { printf '== %s\n' "$*" >&2; }

ci_setup_tmp() {
  if [ -z "${RAILWIM_CI_TMP:-}" ]; then
    RAILWIM_CI_TMP=$(mktemp -d /tmp/railwim-ci.XXXXXX)
  else
    RAILWIM_CI_TMP_GIVEN=1
  fi
  mkdir -p "$RAILWIM_CI_TMP"
  export RAILWIM_CI_TMP
}

# ci_venv PKG...: make (or reuse) the venv and pip-install the given pinned requirements into it.
ci_venv() {
  VENV=${RAILWIM_CI_VENV:-/tmp/railwim-ci-venv}
  if [ ! -x "$VENV/bin/python" ]; then
    ci_log "venv $VENV"
    python3 -m venv "$VENV"
  fi
  ci_log "pip install $*"
  "$VENV/bin/pip" install --quiet --disable-pip-version-check "$@"
  export VENV
}

# ci_build: set BIN to the server binary, building a release binary unless RAILWIM_BIN is given.
ci_build() {
  if [ -n "${RAILWIM_BIN:-}" ]; then
    BIN=$RAILWIM_BIN
  else
    ci_log "cargo build --release"
    cargo build --release --locked --quiet
    BIN=${CARGO_TARGET_DIR:-target}/release/railwim
  fi
  [ -x "$BIN" ] || { echo "no server binary at $BIN" >&2; return 1; }
}

# ci_free_port: print a TCP port on 127.0.0.1 that nothing listens on right now.
ci_free_port() {
  python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1]); s.close()'
}

# ci_start_server [ARGS...]: start a fresh server on a new SQLite file and a free port; sets
# SERVER_PID, PORT, BASE_URL and SERVER_LOG, and waits (up to 60 s) for GET /health to answer 200.
ci_start_server() {
  PORT=$(ci_free_port)
  BASE_URL="http://127.0.0.1:$PORT"
  SERVER_LOG="$RAILWIM_CI_TMP/server-$PORT.log"
  rm -f "$RAILWIM_CI_TMP/db-$PORT.db"*
  ci_log "server $BIN on $BASE_URL (log $SERVER_LOG)"
  "$BIN" serve --db "sqlite://$RAILWIM_CI_TMP/db-$PORT.db" --addr "127.0.0.1:$PORT" "$@" \
    >"$SERVER_LOG" 2>&1 &
  SERVER_PID=$!
  export PORT BASE_URL SERVER_PID SERVER_LOG
  local i
  for i in $(seq 1 600); do
    if ! kill -0 "$SERVER_PID" 2>/dev/null; then
      echo "server exited before answering /health:" >&2; tail -n 30 "$SERVER_LOG" >&2; return 1
    fi
    if python3 - "$BASE_URL/health" <<'PY' 2>/dev/null; then
import sys, urllib.request
sys.exit(0 if urllib.request.urlopen(sys.argv[1], timeout=2).status == 200 else 1)
PY
      return 0
    fi
    sleep 0.1
  done
  echo "server did not answer /health within 60 s" >&2; tail -n 30 "$SERVER_LOG" >&2; return 1
}

# ci_stop_server: SIGTERM the server this script started (then SIGKILL after 10 s).
ci_stop_server() {
  [ -n "${SERVER_PID:-}" ] || return 0
  if kill -0 "$SERVER_PID" 2>/dev/null; then
    kill -TERM "$SERVER_PID" 2>/dev/null || true
    local _
    for _ in $(seq 1 100); do kill -0 "$SERVER_PID" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$SERVER_PID" 2>/dev/null || true
  fi
  wait "$SERVER_PID" 2>/dev/null || true
  SERVER_PID=
}

ci_cleanup() {
  ci_stop_server
  if [ "${RAILWIM_CI_KEEP:-0}" != 1 ] && [ -n "${RAILWIM_CI_TMP:-}" ] && [ -z "${RAILWIM_CI_TMP_GIVEN:-}" ]; then
    rm -rf "$RAILWIM_CI_TMP"
  fi
}
