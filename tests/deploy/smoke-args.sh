#!/usr/bin/env bash
# Runs the real binaries with the arguments the rendered Kubernetes manifests (or the compose
# file) give them, on loopback, with the ConfigMaps laid out as the pods mount them: proves that
# every flag exists, that the mounted robot and scenario load, that the planner accepts the pods'
# model hash and that `hmi status` sees every service healthy.
# Usage: smoke-args.sh k8s RENDERED.yaml BIN_DIR SHARE_DIR   |   smoke-args.sh compose FILE BIN_DIR SHARE_DIR
# Changed for loopback: listen addresses (127.0.0.1:0), the collision target and machine box
# address (the ports the processes printed), paths (/etc/vrc -> a temp dir, /opt/vrc/share/vrc
# -> SHARE_DIR) and --can socketcan:can0 -> --can virtual (this machine has no AF_CAN).
# With TLS arguments (--tls-cert=...: the small-tls overlay, compose.tls.yml) certificates are
# made by scripts/make-certs.sh and laid out as mounted (k8s: each pod's cert-manager Secret,
# tls.crt/tls.key/ca.crt, at /etc/vrc/tls; compose: the certs directory), the policy as its
# ConfigMap or mount, and hmi status runs as the operator. With --health-listen (k8s) that port
# moves to a free loopback one and must answer a plaintext health check.
# Exit 0 all good, 1 failure (printed). Needs node with tools/deploy-validate/node_modules.
set -uo pipefail
MODE="$1" SRC="$(realpath "$2")" BIN="$3" SHARE="$4"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
. "$ROOT/tests/deploy/processes.sh"   # TMP, pids, cleanup on exit

# The args of each program, one per line, from the rendered objects or the compose file.
(cd "$ROOT/tools/deploy-validate" && node --input-type=module -e '
  import { readFileSync, writeFileSync } from "node:fs";
  import { parse, parseAllDocuments } from "yaml";
  const [mode, src, out] = process.argv.slice(1);
  for (const name of ["collisiond", "planner", "machinebox"]) {
    let args;
    if (mode === "k8s") {
      const objs = parseAllDocuments(readFileSync(src, "utf8")).map((d) => d.toJS()).filter(Boolean);
      const c = objs.find((o) => o.kind === "Deployment" && o.metadata.name === name).spec.template.spec.containers[0];
      if (c.command[0] !== name) throw new Error(`${name}: command ${c.command}`);
      args = c.args;
      const env = (c.env || []).filter((e) => e.value !== undefined).map((e) => `${e.name}=${e.value}`);
      writeFileSync(`${out}/${name}.env`, env.join("\n") + (env.length ? "\n" : ""));
    } else {
      const cmd = parse(readFileSync(src, "utf8")).services[name].command;
      if (cmd[0] !== name) throw new Error(`${name}: command ${cmd}`);
      args = cmd.slice(1);
      writeFileSync(`${out}/${name}.env`, "");
    }
    writeFileSync(`${out}/${name}.args`, args.join("\n") + "\n");
  }
' "$MODE" "$SRC" "$TMP") || { echo "smoke: cannot read the args from $SRC"; exit 1; }

# The pods' mounts.
etc="$TMP/etc/vrc"
mkdir -p "$etc/robots/powercube6" "$etc/scenes" "$etc/scenarios"
files="$ROOT/deploy/k8s/base/files"
cp "$files/powercube6.urdf" "$files/joint_limits.yaml" "$etc/robots/powercube6/"
cp "$files/scene-pick-place.yaml" "$etc/scenes/pick-place.yaml"
cp "$files/scenario-pick-place.yaml" "$etc/scenarios/pick-place.yaml"

tls=()   # hmi's flags: the operator's certificate, when the services run TLS
if grep -q '^--tls-cert=' "$TMP/collisiond.args"; then
  certs="$TMP/certs"
  bash "$ROOT/scripts/make-certs.sh" "$certs" || { echo "smoke: make-certs.sh failed"; exit 1; }
  for n in collisiond planner machinebox operator; do
    mkdir -p "$etc/tls/$n"
    cp "$certs/$n.pem" "$etc/tls/$n/tls.crt"
    cp "$certs/$n.key" "$etc/tls/$n/tls.key"
    cp "$certs/ca.pem" "$etc/tls/$n/ca.crt"
  done
  mkdir -p "$etc/authz"
  if [ "$MODE" = k8s ]; then
    cp "$ROOT/deploy/k8s/components/tls/files/authz-policy.yaml" "$etc/authz/"
  else
    cp "$ROOT/deploy/security/authz-policy.yaml" "$etc/authz/"
  fi
  tls=(--tls-cert "$certs/operator.pem" --tls-key "$certs/operator.key" --tls-ca "$certs/ca.pem")
fi

# args NAME [extra sed expressions...]: the program's args, rewritten for loopback.
args() {
  local name="$1"
  shift
  local tls_dir="$etc/tls/$name"                      # k8s: the pod's Secret
  [ "$MODE" = compose ] && tls_dir="${certs:-}"       # compose: the certs directory
  sed -e 's|^--listen=.*|--listen=127.0.0.1:0|' -e 's|^--metrics-listen=.*|--metrics-listen=127.0.0.1:0|' \
    -e 's|^--health-listen=.*|--health-listen=127.0.0.1:0|' -e "s|=/etc/vrc/tls|=$tls_dir|g" \
    -e "s|=/etc/vrc|=$etc|g" -e "s|/opt/vrc/share/vrc|$SHARE|g" -e 's|^--can=socketcan:.*|--can=virtual|' \
    -e 's|^--can-log=.*|--can-log='"$TMP"'/box.candump|' "$@" "$TMP/$name.args"
}
# start NAME ARGS...: runs it, waits for "NAME listening on HOST:PORT", sets PORT.
start() {
  local name="$1"
  shift
  local env=()
  mapfile -t env < <(sed -e "s|/etc/vrc|$etc|g" -e "s|/opt/vrc/share/vrc|$SHARE|g" "$TMP/$name.env")
  env VRC_DATA_DIR="$SHARE" "${env[@]}" "$BIN/$name" "$@" >"$TMP/$name.out" 2>"$TMP/$name.err" &
  pids+=($!)
  local pid=$!
  for _ in $(seq 1 300); do
    PORT=$(sed -n "s/^$name listening on .*:\([0-9]*\)$/\1/p" "$TMP/$name.out")
    if [ -n "$PORT" ]; then return 0; fi
    if ! kill -0 "$pid" 2>/dev/null; then break; fi
    sleep 0.1
  done
  echo "smoke: $name did not start with: $*"
  tail -5 "$TMP/$name.err"
  return 1
}

mapfile -t a < <(args collisiond)
start collisiond "${a[@]}" || exit 1
cport=$PORT
mapfile -t a < <(args machinebox)
start machinebox "${a[@]}" || exit 1
mport=$PORT
mapfile -t a < <(args planner -e "s|^--collision-target=.*|--collision-target=ipv4:127.0.0.1:$cport|" \
  -e "s|^--machinebox=.*|--machinebox=127.0.0.1:$mport|")
start planner "${a[@]}" || exit 1
pport=$PORT
if ! "$BIN/hmi" status --planner "127.0.0.1:$pport" --collisiond "ipv4:127.0.0.1:$cport" "${tls[@]}" \
  >"$TMP/status.out" 2>&1; then
  echo "smoke: hmi status failed:"
  cat "$TMP/status.out"
  exit 1
fi
health=""
if grep -q '^--health-listen=' "$TMP/collisiond.args"; then
  # The kubelet's probe: plaintext, no certificate, grpc.health.v1.Health/Check on the health
  # port. Python's grpcio with raw bytes: an empty request; SERVING is field 1 = 1 (08 01).
  for n in collisiond machinebox planner; do
    hport=$(sed -n "s/^$n health on .*:\([0-9]*\)$/\1/p" "$TMP/$n.out")
    if [ -z "$hport" ]; then echo "smoke: $n printed no health port"; exit 1; fi
    if ! /usr/bin/python3 -c '
import grpc, sys
check = grpc.insecure_channel(sys.argv[1]).unary_unary("/grpc.health.v1.Health/Check")
sys.exit(0 if check(b"", timeout=10) == b"\x08\x01" else 1)' "127.0.0.1:$hport" 2>"$TMP/probe.err"; then
      echo "smoke: $n health port $hport did not answer SERVING without a certificate: $(cat "$TMP/probe.err")"
      exit 1
    fi
  done
  health="; health ports SERVING to a plaintext probe"
fi
echo "smoke: $MODE args: collisiond, machinebox (virtual bus), planner started; hmi status: $(tr -s " \n" " " <"$TMP/status.out")$health"
