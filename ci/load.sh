#!/usr/bin/env bash
# Bounded load run: wrk (Debian's package) against a fresh release server on
# loopback. Four runs of LOAD_DURATION seconds each (default 10) with LOAD_CONNECTIONS (default 8)
# connections on LOAD_THREADS wrk threads (default 1, leaving the other core to the server):
#   GET /health, GET /v1/track-classes, POST /v1/estimates (a prepared, succeeded calibration and
#   a small readings passage of 4 axles x 6 pairs), and a mix (3 health : 3 track-classes :
#   2 GET /v1/estimates/{id} : 2 POST /v1/estimates).
# Prints a markdown table: requests/s, p50, p99, non-2xx, and the server's peak RSS (VmHWM of
# /proc/<pid>/status, cumulative over the runs). Exits non-zero on any non-2xx answer or socket
# error, or if the server dies. Installs wrk with apt-get when it is missing (needs root or sudo).
# LOAD_AUTH=1 runs the server with an API key and sends it on every request.
set -euo pipefail
cd "$(dirname "$0")/.."
. ci/lib.sh

DURATION=${LOAD_DURATION:-10}
CONNS=${LOAD_CONNECTIONS:-8}
THREADS=${LOAD_THREADS:-1}

if ! command -v wrk >/dev/null; then
  ci_log "apt-get install wrk"
  SUDO=; [ "$(id -u)" = 0 ] || SUDO=sudo
  $SUDO apt-get install -y -qq wrk >/dev/null 2>&1 || { $SUDO apt-get update -qq && $SUDO apt-get install -y -qq wrk >/dev/null; }
fi

ci_setup_tmp
trap ci_cleanup EXIT
auth_hdr=()
if [ "${LOAD_AUTH:-0}" = 1 ]; then   # the server with an API key, every request carrying it
  RAILWIM_CI_KEY=$(python3 -c 'import secrets; print(secrets.token_hex(24))')
  export RAILWIM_CI_KEY RAILWIM_API_KEYS="write:$RAILWIM_CI_KEY"
  auth_hdr=(-H "Authorization: Bearer $RAILWIM_CI_KEY")
fi
ci_build
ci_start_server

ci_log "prepare: a calibration (50 profiles), a simulation, its readings passage"
python3 - "$BASE_URL" "$RAILWIM_CI_TMP" <<'PY'
import json, os, sys, time, urllib.request
base, tmp = sys.argv[1], sys.argv[2]
headers = {"Content-Type": "application/json"}
if os.environ.get("RAILWIM_CI_KEY"):
    headers["Authorization"] = "Bearer " + os.environ["RAILWIM_CI_KEY"]
def call(method, path, body=None):
    req = urllib.request.Request(base + path, method=method, data=None if body is None else json.dumps(body).encode(),
                                 headers=headers)
    with urllib.request.urlopen(req, timeout=120) as r:
        return json.loads(r.read())
cal = call("POST", "/v1/calibrations", {"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "profiles": 50, "seed": 1})
for _ in range(600):
    job = call("GET", f"/v1/calibrations/{cal['id']}")
    if job["status"] == "succeeded": break
    if job["status"] in ("failed", "cancelled"): sys.exit(f"calibration {job['status']}")
    time.sleep(0.2)
else:
    sys.exit("calibration did not finish in 120 s")
sim = call("POST", "/v1/simulations", {"vehicle": "alfa-pendular", "speed_mps": 40, "profile": {"track_class": 7, "seed": 3}, "noise_n": 200})
body = {"calibration_id": cal["id"], "passage": {"speed_mps": sim["speed_mps"], "pair_readings_n": sim["pair_readings_n"],
        "unsprung_mass_kg": sim["unsprung_mass_kg"]}}
est = call("POST", "/v1/estimates", body)
assert len(est["axles"]) == len(sim["static_axle_loads_n"]), est
open(f"{tmp}/estimate_body.json", "w").write(json.dumps(body))
open(f"{tmp}/estimate_id", "w").write(est["id"])
PY
BODY=$(cat "$RAILWIM_CI_TMP/estimate_body.json")
EST_ID=$(cat "$RAILWIM_CI_TMP/estimate_id")
echo "estimate body: ${#BODY} bytes"

cat >"$RAILWIM_CI_TMP/post_estimate.lua" <<LUA
wrk.method = "POST"
wrk.headers["Content-Type"] = "application/json"
wrk.body = [==[$BODY]==]
LUA
cat >"$RAILWIM_CI_TMP/mixed.lua" <<LUA
local body = [==[$BODY]==]
local reqs = {}
local n = 0
function init(args)
  local json = { ["Content-Type"] = "application/json" }
  local auth = nil
  if wrk.headers["Authorization"] then
    auth = { ["Authorization"] = wrk.headers["Authorization"] }
    json["Authorization"] = wrk.headers["Authorization"]
  end
  local mix = { "/health", "/health", "/health", "/v1/track-classes", "/v1/track-classes", "/v1/track-classes",
                "/v1/estimates/$EST_ID", "/v1/estimates/$EST_ID" }
  for _, p in ipairs(mix) do reqs[#reqs + 1] = wrk.format("GET", p, auth) end
  reqs[#reqs + 1] = wrk.format("POST", "/v1/estimates", json, body)
  reqs[#reqs + 1] = wrk.format("POST", "/v1/estimates", json, body)
end
function request()
  n = n + 1
  return reqs[(n % #reqs) + 1]
end
LUA

wal_mib() {
  local f
  for f in "$RAILWIM_CI_TMP"/db-*.db-wal; do
    if [ -f "$f" ]; then echo $(( $(stat -c %s "$f") / 1048576 )); return; fi
  done
  echo 0
}
rss_kib() { awk -v k="$1:" '$1 == k { print $2 }' "/proc/$SERVER_PID/status"; }
echo
echo "wrk $THREADS thread(s), $CONNS connections, ${DURATION}s per run, server pid $SERVER_PID on $(nproc) cores, API key: ${LOAD_AUTH:-0}"
echo
echo "| run | requests | req/s | p50 | p99 | non-2xx | errors | peak RSS (VmHWM) | WAL file after |"
echo "|---|---:|---:|---:|---:|---:|---:|---:|---:|"
failed=0
run() { # run LABEL PATH [LUA]
  local label=$1 path=$2 lua=${3:-} out
  out="$RAILWIM_CI_TMP/wrk-$(echo "$label" | tr -c 'a-z0-9' '_').txt"
  if [ -n "$lua" ]; then
    wrk -t"$THREADS" -c"$CONNS" -d"${DURATION}s" --latency --timeout 10s "${auth_hdr[@]}" -s "$lua" "$BASE_URL$path" >"$out" 2>&1
  else
    wrk -t"$THREADS" -c"$CONNS" -d"${DURATION}s" --latency --timeout 10s "${auth_hdr[@]}" "$BASE_URL$path" >"$out" 2>&1
  fi
  local rps p50 p99 total non2xx errs
  rps=$(awk '/^Requests\/sec:/ { print $2 }' "$out")
  total=$(awk '/requests in/ { print $1 }' "$out")
  p50=$(awk '$1 == "50%" { print $2 }' "$out")
  p99=$(awk '$1 == "99%" { print $2 }' "$out")
  non2xx=$(awk '/Non-2xx or 3xx responses:/ { print $NF }' "$out"); non2xx=${non2xx:-0}
  errs=$(awk '/Socket errors:/ { gsub(",", ""); print $4 + $6 + $8 + $10 }' "$out"); errs=${errs:-0}
  echo "| $label | $total | $rps | $p50 | $p99 | $non2xx | $errs | $(( $(rss_kib VmHWM) / 1024 )) MiB | $(wal_mib) MiB |"
  if [ "$non2xx" != 0 ] || [ "$errs" != 0 ] || [ -z "$rps" ]; then failed=1; cat "$out" >&2; fi
}
echo "| (idle, after set-up) | | | | | | | $(( $(rss_kib VmHWM) / 1024 )) MiB | $(wal_mib) MiB |"
run "GET /health" /health
run "GET /v1/track-classes" /v1/track-classes
run "POST /v1/estimates" /v1/estimates "$RAILWIM_CI_TMP/post_estimate.lua"
run "mixed 3:3:2:2" / "$RAILWIM_CI_TMP/mixed.lua"
echo
echo "server after the runs: VmRSS $(( $(rss_kib VmRSS) / 1024 )) MiB, VmHWM $(( $(rss_kib VmHWM) / 1024 )) MiB; database and WAL $(du -shc "$RAILWIM_CI_TMP"/db-*.db* | tail -n 1 | cut -f1)"
if ! kill -0 "$SERVER_PID" 2>/dev/null; then echo "the server died" >&2; failed=1; fi
exit "$failed"
