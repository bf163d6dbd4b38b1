#!/usr/bin/env bash
# The container image built and run for real, without a registry (docs/deploy.md, "The container,
# built and run"): docker/Dockerfile's runtime stage is built with podman on a Debian trixie base
# made here with debootstrap, around a server binary built on this host (RAILWIM_BIN, else the
# release binary), then run as docker/compose.yaml runs it (read-only root with a tmpfs /tmp, no
# capabilities, a named volume for /data, the API keys from a mounted file, published on
# 127.0.0.1 only) and checked through its API.
#
#   ci/container.sh        # as root (debootstrap, rootful podman); .ci/run calls it
#
# Environment (all optional):
#   RAILWIM_BIN            the server binary to put in the image (default target/release/railwim,
#                          built with `cargo build --release --locked` only if missing)
#   RAILWIM_BASE_IMAGE     the local base image (default localhost/railwim-base:trixie); reused if
#                          it exists, made with debootstrap otherwise (`podman rmi` it to refresh)
#   DEBIAN_MIRROR          debootstrap's mirror (default http://deb.debian.org/debian)
#
# Why these podman flags (docs/deploy.md): crun cannot set rlimits on these machines, so podman
# runs with `--runtime runc` and explicit `--ulimit`s; `--format docker` because the OCI image
# format has no HEALTHCHECK (buildah drops it); `--pull=never`, nothing is to be fetched.
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=ci/lib.sh
. ci/lib.sh

IMAGE=localhost/railwim:ci
BASE=${RAILWIM_BASE_IMAGE:-localhost/railwim-base:trixie}
MIRROR=${DEBIAN_MIRROR:-http://deb.debian.org/debian}
NAME="railwim-ci-$$"
VOLUME="railwim-ci-data-$$"
PODMAN=(podman --runtime runc)
ULIMITS=(--ulimit nofile=1024:1024 --ulimit nproc=1024:1024)
t_start=$SECONDS

die() { printf 'container: FAIL: %s\n' "$*" >&2; exit 1; }
step() { ci_log "container: $*"; }

[ "$(id -u)" = 0 ] || die "run as root (debootstrap and rootful podman need it)"

ci_setup_tmp
cleanup() {
  "${PODMAN[@]}" rm -f -t 0 "$NAME" >/dev/null 2>&1 || true
  "${PODMAN[@]}" volume rm -f "$VOLUME" >/dev/null 2>&1 || true
  ci_cleanup
}
trap cleanup EXIT

# ---- tools -------------------------------------------------------------------------------------
missing=()
for tool in podman:podman runc:runc buildah:buildah debootstrap:debootstrap podman-compose:podman-compose curl:curl; do
  command -v "${tool%%:*}" >/dev/null || missing+=("${tool#*:}")
done
if [ "${#missing[@]}" -gt 0 ]; then
  step "apt-get install ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
fi
step "$(podman --version), $(buildah --version | cut -d' ' -f1-3), $(runc --version | head -n 1)"

# ---- the Dockerfile's dependency layer stubs every crate and target the manifests declare -------
# Cargo refuses a workspace whose member manifests are missing, or a manifest whose [[bench]] and
# [[test]] files are missing, and the build stage cannot be built here (no Rust image): this keeps
# the stage's lists from falling behind the manifests.
python3 - docker/Dockerfile <<'PY' || die "docker/Dockerfile's dependency layer lacks stubs (above)"
import glob, sys, tomllib
manifest = tomllib.load(open("Cargo.toml", "rb"))
dockerfile = open(sys.argv[1]).read()
lacking = [f"{t.get('path', d + '/' + t['name'] + '.rs')}" for kind, d in (("bench", "benches"), ("test", "tests"))
           for t in manifest.get(kind, []) if f"{d}/{t['name']}" not in dockerfile]
members = sorted(m for pattern in manifest["workspace"]["members"] for m in glob.glob(pattern))
stubbed = next((line.split("for c in ")[1].split(";")[0].split() for line in dockerfile.splitlines() if "for c in " in line), [])
lacking += [f"{m}/Cargo.toml" for m in members
            if f"COPY {m}/Cargo.toml {m}/" not in dockerfile or f"{m.split('/')[-1]}" not in stubbed]
for path in lacking:
    print(f"container: the workspace declares {path}, which the build stage does not copy or stub", file=sys.stderr)
sys.exit(1 if lacking else 0)
PY
step "the build stage copies every crate's manifest and stubs every target of the manifests"

# ---- docker/compose.yaml: secrets from files, a tmpfs for every read-only root ------------------
# No postgres image can be pulled here, so the PostgreSQL profile is checked as written (the
# replicas' pgpass path is tested natively: docs/deploy.md); its SQLite service is run below.
YAML_PY=python3
if ! python3 -c 'import yaml' 2>/dev/null; then
  ci_venv pyyaml==6.0.2
  YAML_PY="$VENV/bin/python"
fi
"$YAML_PY" - docker/compose.yaml <<'PY' || die "docker/compose.yaml (above)"
import sys, urllib.parse, yaml
doc = yaml.safe_load(open(sys.argv[1]))
declared, errors = set(doc.get("secrets", {})), []
def secret_file(name, svc, var):
    path = svc.get("environment", {}).get(var, "")
    if not path.startswith("/run/secrets/") or path.rsplit("/", 1)[1] not in svc.get("secrets", []):
        errors.append(f"{name}: {var} is not one of its /run/secrets files")
for name, svc in doc["services"].items():
    env = svc.get("environment", {})
    for s in svc.get("secrets", []):
        if s not in declared:
            errors.append(f"{name}: secret {s} is not declared")
    if svc.get("read_only") and "/tmp" not in svc.get("tmpfs", []):
        errors.append(f"{name}: a read-only root without a tmpfs /tmp")
    if "postgres" in str(svc.get("image")):
        secret_file(name, svc, "POSTGRES_PASSWORD_FILE")
        if "POSTGRES_PASSWORD" in env:
            errors.append(f"{name}: POSTGRES_PASSWORD in the environment")
        continue
    secret_file(name, svc, "RAILWIM_API_KEYS_FILE")
    if "RAILWIM_API_KEYS" in env:
        errors.append(f"{name}: RAILWIM_API_KEYS in the environment")
    cmd = svc.get("command", [])
    if "--db" in cmd:
        url = cmd[cmd.index("--db") + 1]
        if url.startswith("postgres"):
            if urllib.parse.urlsplit(url).password is not None:
                errors.append(f"{name}: a password in --db")
            secret_file(name, svc, "PGPASSFILE")
for e in errors:
    print(f"container: docker/compose.yaml: {e}", file=sys.stderr)
sys.exit(1 if errors else 0)
PY
step "docker/compose.yaml: secrets from files only, a tmpfs /tmp for every read-only root"

# ---- the binary --------------------------------------------------------------------------------
RAILWIM_BIN=${RAILWIM_BIN:-${CARGO_TARGET_DIR:-target}/release/railwim}
if [ ! -x "$RAILWIM_BIN" ]; then
  step "no binary at $RAILWIM_BIN: building it"
  unset RAILWIM_BIN
fi
ci_build
step "binary $BIN ($(du -h "$BIN" | cut -f1), built against glibc $(ldd --version | head -n 1 | awk '{print $NF}'))"

# ---- the base image ----------------------------------------------------------------------------
if "${PODMAN[@]}" image exists "$BASE"; then
  step "base image $BASE exists: reused"
else
  t0=$SECONDS
  step "base image $BASE: debootstrap --variant=minbase trixie ($MIRROR)"
  root="$RAILWIM_CI_TMP/rootfs"
  if ! debootstrap --variant=minbase trixie "$root" "$MIRROR" >"$RAILWIM_CI_TMP/debootstrap.log" 2>&1; then
    tail -n 20 "$RAILWIM_CI_TMP/debootstrap.log" >&2
    die "debootstrap failed (log above)"
  fi
  # As Debian's slim images: no package lists, caches, documentation or translations.
  rm -rf "$root"/var/lib/apt/lists/* "$root"/var/cache/apt/* "$root"/usr/share/doc/* \
    "$root"/usr/share/man/* "$root"/usr/share/locale/*
  # Imported under a temporary name and tagged last, so an interrupted run leaves no base behind.
  tar -C "$root" -c . | "${PODMAN[@]}" import --quiet - "$BASE-partial-$$" >/dev/null
  "${PODMAN[@]}" tag "$BASE-partial-$$" "$BASE"
  "${PODMAN[@]}" untag "$BASE" "$BASE-partial-$$"  # that one name only (no name: every name)
  rm -rf "$root"
  step "base image $BASE made in $((SECONDS - t0)) s"
fi
step "base: $("${PODMAN[@]}" run --rm --pull=never "${ULIMITS[@]}" "$BASE" cat /etc/debian_version | sed 's/^/Debian /'), $("${PODMAN[@]}" run --rm --pull=never "${ULIMITS[@]}" "$BASE" ldd --version | head -n 1)"

# ---- build the Dockerfile's runtime stage ----------------------------------------------------------
# The build stage's output, /out/railwim, handed in as the build context named `build`; the main
# context is empty (the runtime stage copies nothing from it).
mkdir -p "$RAILWIM_CI_TMP/build/out" "$RAILWIM_CI_TMP/context"
install -m 0755 "$BIN" "$RAILWIM_CI_TMP/build/out/railwim"
t0=$SECONDS
step "podman build --target runtime -t $IMAGE (docker/Dockerfile, FROM $BASE)"
if ! "${PODMAN[@]}" build --pull=never --format docker "${ULIMITS[@]}" \
  --target runtime --build-arg "RUNTIME_BASE=$BASE" \
  --build-context "build=$RAILWIM_CI_TMP/build" \
  -f docker/Dockerfile -t "$IMAGE" "$RAILWIM_CI_TMP/context" >"$RAILWIM_CI_TMP/build.log" 2>&1; then
  cat "$RAILWIM_CI_TMP/build.log" >&2
  die "podman build failed (log above)"
fi
grep -q 'rust:' "$RAILWIM_CI_TMP/build.log" && { cat "$RAILWIM_CI_TMP/build.log" >&2; die "the build stage ran (log above)"; }
step "built $IMAGE in $((SECONDS - t0)) s: $("${PODMAN[@]}" image inspect --format '{{.Size}}' "$IMAGE" | awk '{printf "%.0f MB", $1 / 1e6}')"
health_cmd=$("${PODMAN[@]}" image inspect --format '{{.HealthCheck.Test}}' "$IMAGE")
case "$health_cmd" in *"/health"*) ;; *) die "the image has no HEALTHCHECK on /health (got: $health_cmd)" ;; esac
version=$("${PODMAN[@]}" run --rm --pull=never "${ULIMITS[@]}" "$IMAGE" --version) \
  || die "the host-built binary does not run on the image's base"
step "the binary runs on the base: $version"

# ---- run it as compose does ----------------------------------------------------------------------
# Throw-away keys, in files only: the keys file mounted into the container (owned by the image's
# user, 0400) and curl's header files (0600); never a key on a command line.
umask 077
gen_key() { python3 -c 'import secrets; print(secrets.token_hex(24))'; }
write_key=$(gen_key)
read_key=$(gen_key)
keys="$RAILWIM_CI_TMP/api-keys"
printf '# scope key (docs/service.md "Access")\nwrite %s\nread %s\n' "$write_key" "$read_key" >"$keys"
chown 10001:10001 "$keys"
chmod 0400 "$keys"
printf 'Authorization: Bearer %s\n' "$write_key" >"$RAILWIM_CI_TMP/write.hdr"
printf 'Authorization: Bearer %s\n' "$read_key" >"$RAILWIM_CI_TMP/read.hdr"
unset write_key read_key
umask 022

PORT=$(ci_free_port)
URL="http://127.0.0.1:$PORT"
"${PODMAN[@]}" volume create "$VOLUME" >/dev/null
step "podman run $IMAGE: read-only root, tmpfs /tmp, volume $VOLUME on /data, keys from a file, on $URL"
"${PODMAN[@]}" run -d --pull=never --name "$NAME" "${ULIMITS[@]}" \
  --read-only --read-only-tmpfs=false --tmpfs /tmp:rw,nosuid,nodev,size=64m \
  --cap-drop ALL --security-opt no-new-privileges \
  -v "$VOLUME:/data" \
  --mount "type=bind,source=$keys,destination=/run/secrets/railwim_api_keys,ro" \
  -e RAILWIM_API_KEYS_FILE=/run/secrets/railwim_api_keys \
  -p "127.0.0.1:$PORT:8080" "$IMAGE" >/dev/null

fail_with_logs() {
  printf 'container: FAIL: %s; the container'"'"'s log:\n' "$*" >&2
  "${PODMAN[@]}" logs "$NAME" 2>&1 | tail -n 40 >&2 || true
  exit 1
}

# http METHOD PATH [HEADER_FILE] [JSON]: sets STATUS and BODY (the response's).
http() {
  local args=(-sS -o "$RAILWIM_CI_TMP/body" -w '%{http_code}' -X "$1" --max-time 30)
  [ -n "${3:-}" ] && args+=(-H "@$RAILWIM_CI_TMP/$3.hdr")
  [ -n "${4:-}" ] && args+=(-H 'Content-Type: application/json' --data-binary "$4")
  STATUS=$(curl "${args[@]}" "$URL$2") || STATUS=000
  BODY=$(cat "$RAILWIM_CI_TMP/body" 2>/dev/null || true)
}
expect() { # expect STATUS WHAT
  [ "$STATUS" = "$1" ] || fail_with_logs "$2: expected $1, got $STATUS: $BODY"
}
json() { python3 -c 'import json, sys; v = json.load(sys.stdin)
for k in sys.argv[1].split("."): v = v[k]
print(v if isinstance(v, str) else json.dumps(v))' "$1" <<<"$BODY"; }

# wait_healthy WHAT: up to 240 tries half a second apart, failing early if the container stopped.
wait_healthy() {
  local i
  for i in $(seq 1 240); do
    [ "$("${PODMAN[@]}" inspect --format '{{.State.Running}}' "$NAME")" = true ] \
      || fail_with_logs "the container stopped before answering /health ($1)"
    http GET /health
    if [ "$STATUS" = 200 ]; then
      step "GET /health: 200 $BODY ($1, try $i)"
      return 0
    fi
    sleep 0.5
  done
  fail_with_logs "no 200 from /health after 240 tries ($1)"
}

wait_healthy "first start"

step "podman healthcheck run (the image's HEALTHCHECK)"
out=$("${PODMAN[@]}" healthcheck run "$NAME" 2>&1) || fail_with_logs "the image's HEALTHCHECK failed: $out"
state=$("${PODMAN[@]}" inspect --format '{{.State.Health.Status}}' "$NAME")
[ "$state" = healthy ] || fail_with_logs "health state is '$state' after a passing check"
step "HEALTHCHECK: ${out:-passed}, state $state"

# The smallest calibration an estimate can use: two profiles (its interval needs a Std).
http POST /v1/calibrations write \
  '{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "profiles": 2, "seed": 1}'
expect 202 "POST /v1/calibrations with the write key"
cal=$(json id)
step "POST /v1/calibrations (write key): 202, $cal $(json status)"
status=
for i in $(seq 1 600); do
  http GET "/v1/calibrations/$cal" read
  expect 200 "GET /v1/calibrations/$cal"
  status=$(json status)
  case "$status" in succeeded | failed | cancelled) break ;; esac
  sleep 0.2
done
[ "$status" = succeeded ] || fail_with_logs "calibration $cal ended '$status' after $i polls: $BODY"
step "calibration $cal succeeded (poll $i): static_n $(json result.static_n)"

# A passage of the vehicle's 4 axles on the default 6 pairs, each reading near its static load.
readings='[[1.3e5,1.3e5,1.3e5,1.3e5,1.3e5,1.3e5],[1.3e5,1.3e5,1.3e5,1.3e5,1.3e5,1.3e5],[1.3e5,1.3e5,1.3e5,1.3e5,1.3e5,1.3e5],[1.3e5,1.3e5,1.3e5,1.3e5,1.3e5,1.3e5]]'
http POST /v1/estimates write \
  "{\"calibration_id\": \"$cal\", \"passage\": {\"speed_mps\": 40.0, \"pair_readings_n\": $readings}}"
expect 201 "POST /v1/estimates with the write key"
est=$(json id)
est_body=$BODY
step "POST /v1/estimates (write key): 201, $est"

# ---- a restart keeps the data ------------------------------------------------------------------
step "podman stop (SIGTERM)"
"${PODMAN[@]}" stop -t 15 "$NAME" >/dev/null
code=$("${PODMAN[@]}" inspect --format '{{.State.ExitCode}}' "$NAME")
[ "$code" = 0 ] || fail_with_logs "exit code $code after SIGTERM"
step "clean exit after SIGTERM (exit code 0); podman start"
"${PODMAN[@]}" start "$NAME" >/dev/null
wait_healthy "after the restart"
http GET "/v1/estimates/$est" read
expect 200 "GET /v1/estimates/$est after the restart"
python3 -c 'import json, sys; sys.exit(json.loads(sys.argv[1]) != json.loads(sys.argv[2]))' "$BODY" "$est_body" \
  || fail_with_logs "estimate $est came back different after the restart: $BODY"
http GET "/v1/calibrations/$cal" read
expect 200 "GET /v1/calibrations/$cal after the restart"
[ "$(json status)" = succeeded ] || fail_with_logs "calibration $cal is '$(json status)' after the restart"
step "after the restart: $est reads back identical (read key), $cal still succeeded"

# ---- access --------------------------------------------------------------------------------------
http POST /v1/estimates read \
  "{\"calibration_id\": \"$cal\", \"passage\": {\"speed_mps\": 40.0, \"pair_readings_n\": $readings}}"
expect 403 "POST /v1/estimates with the read key"
step "POST /v1/estimates with the read key: 403"
http GET "/v1/estimates/$est"
expect 401 "GET /v1/estimates/$est without a key"
step "GET /v1/estimates/$est without a key: 401"

"${PODMAN[@]}" rm -f -t 15 "$NAME" >/dev/null
"${PODMAN[@]}" volume rm "$VOLUME" >/dev/null
step "container and volume removed"

# ---- docker/compose.yaml's SQLite service, with podman-compose --------------------------------------
# The compose file as written, on the image just built (tagged as the file's `railwim:latest`, so
# nothing is built), its secrets from this run's directory (RAILWIM_SECRETS) and a free port
# (RAILWIM_PORT). Debian's podman-compose is not Docker Compose, but it maps read_only, tmpfs,
# secrets, cap_drop and security_opt to the same podman flags.
secrets="$RAILWIM_CI_TMP/secrets"
mkdir -m 0755 "$secrets"
cp -p "$keys" "$secrets/railwim_api_keys"
"${PODMAN[@]}" tag "$IMAGE" localhost/railwim:latest
PROJECT="railwim-ci-$$"
PORT=$(ci_free_port)
URL="http://127.0.0.1:$PORT"
NAME="${PROJECT}_railwim_1"
compose() {
  RAILWIM_SECRETS="$secrets" RAILWIM_PORT="$PORT" podman-compose --podman-args=--runtime=runc \
    --podman-run-args="${ULIMITS[*]} --pull=never" -p "$PROJECT" -f docker/compose.yaml "$@" \
    >>"$RAILWIM_CI_TMP/compose.log" 2>&1
}
compose_down() {
  compose down -v -t 15 || true
  "${PODMAN[@]}" network rm -f "${PROJECT}_default" >/dev/null 2>&1 || true
  "${PODMAN[@]}" untag localhost/railwim:latest localhost/railwim:latest >/dev/null 2>&1 || true
}
trap 'compose_down; cleanup' EXIT
step "podman-compose up railwim (docker/compose.yaml) on $URL"
compose up -d railwim || { cat "$RAILWIM_CI_TMP/compose.log" >&2; die "podman-compose up failed (log above)"; }
wait_healthy "docker/compose.yaml"
ro=$("${PODMAN[@]}" inspect --format '{{.HostConfig.ReadonlyRootfs}} {{.HostConfig.Tmpfs}}' "$NAME")
case "$ro" in "true "*"/tmp"*) ;; *) fail_with_logs "compose's container is not read-only with a tmpfs /tmp: $ro" ;; esac
http POST /v1/calibrations write \
  '{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "profiles": 2, "seed": 2}'
expect 202 "POST /v1/calibrations to compose's service with the write key"
http GET /v1/calibrations
expect 401 "GET /v1/calibrations from compose's service without a key"
step "compose: read-only root and tmpfs /tmp ($ro), keys from the secret: a write is 202, no key 401"
compose_down
trap cleanup EXIT
step "compose's container, volume and network removed; ok in $((SECONDS - t_start)) s"
