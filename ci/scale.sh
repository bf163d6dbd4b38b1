#!/usr/bin/env bash
# The measurements of docs/measurements.md, by hand (not a CI gate):
#   1. SQLite's WAL under a sustained write burst: wrk, SCALE_CONNECTIONS (8) connections posting
#      estimates for SCALE_BURST seconds (60), the -wal file's size sampled every second.
#   2. Latency at a fixed offered rate: examples/fixed_rate.rs (open loop, latency from when each
#      request was due) posting estimates at SCALE_RATE/s (2000) for SCALE_SECONDS (20), by
#      simulation_id, on SQLite, on PostgreSQL with one replica, and on PostgreSQL with two: each
#      engine's first run (cold) and a run after it (warm; on PostgreSQL after a CHECKPOINT).
#   3. Estimate throughput, closed loop (wrk, SCALE_CONNECTIONS connections, SCALE_SECONDS s), on
#      PostgreSQL with one replica and with two (the connections split over both).
# PostgreSQL: a throw-away cluster (initdb as the postgres user on a temp directory, fsync on, the
# distribution's defaults otherwise), stopped and removed at exit. Needs wrk and postgresql (apt).
# RAILWIM_BIN and RAILWIM_LOADGEN name prebuilt binaries (default: release builds of both).
set -euo pipefail
cd "$(dirname "$0")/.."
. ci/lib.sh

BURST=${SCALE_BURST:-60}
CONNS=${SCALE_CONNECTIONS:-8}
RATE=${SCALE_RATE:-2000}
SECONDS_EACH=${SCALE_SECONDS:-20}

ci_setup_tmp
PIDS=()
PGBIN=$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -n 1)
AS_PG=(); [ "$(id -u)" = 0 ] && AS_PG=(runuser -u postgres --)
cleanup() {
  for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null || true; done
  [ -d "$RAILWIM_CI_TMP/pg" ] && "${AS_PG[@]}" "$PGBIN/pg_ctl" -D "$RAILWIM_CI_TMP/pg/data" -m fast stop >/dev/null 2>&1 || true
  ci_cleanup
}
trap cleanup EXIT
ci_build
if [ -z "${RAILWIM_LOADGEN:-}" ]; then
  cargo build --release --locked --quiet --example fixed_rate
  RAILWIM_LOADGEN=${CARGO_TARGET_DIR:-target}/release/examples/fixed_rate
fi
LOADGEN=$RAILWIM_LOADGEN

# start_server URL: a server on URL and a free port; sets URL_OUT to its base URL, remembers its pid.
start_server() {
  local port log
  port=$(ci_free_port)
  log="$RAILWIM_CI_TMP/server-$port.log"
  "$BIN" serve --db "$1" --addr "127.0.0.1:$port" >"$log" 2>&1 &
  PIDS+=($!)
  for _ in $(seq 1 300); do
    curl -fsS "http://127.0.0.1:$port/health" >/dev/null 2>&1 && { URL_OUT="http://127.0.0.1:$port"; return; }
    sleep 0.1
  done
  echo "server on $1 did not come up" >&2; tail -n 20 "$log" >&2; return 1
}

# prepare BASE: a succeeded 50-profile calibration and a stored simulation; writes the estimate
# body (by simulation_id) to $RAILWIM_CI_TMP/body.json.
prepare() {
  python3 - "$1" "$RAILWIM_CI_TMP/body.json" <<'PY'
import json, sys, time, urllib.request
base, out = sys.argv[1], sys.argv[2]
def call(method, path, body=None):
    req = urllib.request.Request(base + path, method=method, data=None if body is None else json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=120) as r:
        return json.loads(r.read())
cal = call("POST", "/v1/calibrations", {"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "profiles": 50, "seed": 1})
for _ in range(600):
    if call("GET", f"/v1/calibrations/{cal['id']}")["status"] == "succeeded": break
    time.sleep(0.2)
sim = call("POST", "/v1/simulations", {"vehicle": "alfa-pendular", "speed_mps": 40, "profile": {"track_class": 7, "seed": 3}, "noise_n": 200})
json.dump({"calibration_id": cal["id"], "simulation_id": sim["id"]}, open(out, "w"))
PY
}

wrk_post() { # wrk_post SECONDS URL… : closed-loop POST /v1/estimates; prints req/s p50 p99
  local secs=$1; shift
  local n=$# per=$(( CONNS / $# )) out i=0
  for url in "$@"; do
    cat >"$RAILWIM_CI_TMP/post.lua" <<LUA
wrk.method = "POST"
wrk.headers["Content-Type"] = "application/json"
wrk.body = [==[$(cat "$RAILWIM_CI_TMP/body.json")]==]
LUA
    wrk -t1 -c"$per" -d"${secs}s" --latency -s "$RAILWIM_CI_TMP/post.lua" "$url/v1/estimates" >"$RAILWIM_CI_TMP/wrk-$i.txt" 2>&1 &
    i=$((i + 1))
  done
  wait $(jobs -p | tail -n "$n") 2>/dev/null || true
  for j in $(seq 0 $((n - 1))); do
    out="$RAILWIM_CI_TMP/wrk-$j.txt"
    echo "  $(awk '/^Requests\/sec:/ { print $2 }' "$out") req/s, p50 $(awk '$1 == "50%" { print $2 }' "$out"), p99 $(awk '$1 == "99%" { print $2 }' "$out"), non-2xx $(awk '/Non-2xx/ { print $NF }' "$out")"
  done
}

echo "== 1. SQLite WAL over a ${BURST} s write burst ($CONNS connections)"
DB="$RAILWIM_CI_TMP/wal.db"
start_server "sqlite://$DB"; SQ=$URL_OUT
prepare "$SQ"
cat >"$RAILWIM_CI_TMP/post.lua" <<LUA
wrk.method = "POST"
wrk.headers["Content-Type"] = "application/json"
wrk.body = [==[$(cat "$RAILWIM_CI_TMP/body.json")]==]
LUA
wrk -t1 -c"$CONNS" -d"${BURST}s" --latency -s "$RAILWIM_CI_TMP/post.lua" "$SQ/v1/estimates" >"$RAILWIM_CI_TMP/wal-wrk.txt" 2>&1 &
WRK=$!
max=0; samples=()
for s in $(seq 1 "$BURST"); do
  sleep 1
  w=$(stat -c %s "$DB-wal" 2>/dev/null || echo 0)
  [ "$w" -gt "$max" ] && max=$w
  samples+=("$((w / 1048576))")
done
wait "$WRK" || true
echo "  WAL MiB each second: ${samples[*]}"
echo "  WAL peak $((max / 1048576)) MiB; database $(( $(stat -c %s "$DB") / 1048576 )) MiB; $(awk '/^Requests\/sec:/ { print $2 }' "$RAILWIM_CI_TMP/wal-wrk.txt") estimates/s, p99 $(awk '$1 == "99%" { print $2 }' "$RAILWIM_CI_TMP/wal-wrk.txt")"
sleep 3
echo "  WAL 3 s after the burst: $(( $(stat -c %s "$DB-wal" 2>/dev/null || echo 0) / 1048576 )) MiB"

echo "== 2. fixed rate $RATE/s for $SECONDS_EACH s, estimates by simulation_id"
echo "SQLite, cold (the first run on the database):"
"$LOADGEN" "$SQ/v1/estimates" "$RATE" "$SECONDS_EACH" "$RAILWIM_CI_TMP/body.json" || true
echo "SQLite, warm (the same again):"
"$LOADGEN" "$SQ/v1/estimates" "$RATE" "$SECONDS_EACH" "$RAILWIM_CI_TMP/body.json" || true
kill "${PIDS[0]}"; wait "${PIDS[0]}" 2>/dev/null || true

mkdir -p "$RAILWIM_CI_TMP/pg"
chmod 711 "$RAILWIM_CI_TMP"   # the postgres user must reach its directory inside
[ "$(id -u)" = 0 ] && chown postgres:postgres "$RAILWIM_CI_TMP/pg"
"${AS_PG[@]}" "$PGBIN/initdb" -D "$RAILWIM_CI_TMP/pg/data" -A trust -U postgres -E UTF8 --locale=C >/dev/null
PGPORT=$(ci_free_port)
"${AS_PG[@]}" "$PGBIN/pg_ctl" -D "$RAILWIM_CI_TMP/pg/data" -l "$RAILWIM_CI_TMP/pg/log" -w \
  -o "-p $PGPORT -k $RAILWIM_CI_TMP/pg -c listen_addresses=127.0.0.1" start >/dev/null
"$PGBIN/createdb" -h 127.0.0.1 -p "$PGPORT" -U postgres scale
PGURL="postgres://postgres@127.0.0.1:$PGPORT/scale"
start_server "$PGURL"; P1=$URL_OUT
prepare "$P1"
# A fresh cluster has one WAL segment: until a checkpoint recycles used ones, each new 16 MiB
# segment is created and zero-filled by the committing backend (wal_init_zero), a stall every few
# seconds at this rate. A cluster in service recycles them at every checkpoint: the warm runs
# follow the cold one and a CHECKPOINT (docs/measurements.md).
pg_checkpoint() { "$PGBIN/psql" -h 127.0.0.1 -p "$PGPORT" -U postgres -qAtc CHECKPOINT scale; }
echo "PostgreSQL, one replica, cold (a fresh cluster):"
"$LOADGEN" "$P1/v1/estimates" "$RATE" "$SECONDS_EACH" "$RAILWIM_CI_TMP/body.json" || true
pg_checkpoint
echo "PostgreSQL, one replica, warm (after the cold run and a CHECKPOINT):"
"$LOADGEN" "$P1/v1/estimates" "$RATE" "$SECONDS_EACH" "$RAILWIM_CI_TMP/body.json" || true
start_server "$PGURL"; P2=$URL_OUT
pg_checkpoint
echo "PostgreSQL, two replicas, warm:"
"$LOADGEN" "$P1/v1/estimates,$P2/v1/estimates" "$RATE" "$SECONDS_EACH" "$RAILWIM_CI_TMP/body.json" || true

echo "== 3. closed-loop estimate throughput on PostgreSQL ($CONNS connections, $SECONDS_EACH s)"
echo "one replica:"
wrk_post "$SECONDS_EACH" "$P1"
echo "two replicas (connections split):"
wrk_post "$SECONDS_EACH" "$P1" "$P2"
