#!/usr/bin/env bash
# Runs the real binaries with the arguments the rendered Kubernetes manifests (or the compose
# file) give them, on loopback, with the ConfigMaps laid out as the pods mount them: proves that
# every flag exists, that the mounted robot and scenario load, that the planner accepts the pods'
# model hash and that `hmi status` sees every service healthy.
# Usage: smoke-args.sh k8s RENDERED.yaml BIN_DIR SHARE_DIR   |   smoke-args.sh compose FILE BIN_DIR SHARE_DIR
# Every machine box the files define is started (one per robot); the planner's robot list (the
# vrc-robots ConfigMap, or compose's mounted robots.yaml) is laid out as mounted with each robot's
# box address replaced by that box's loopback port.
# Changed for loopback: listen addresses (127.0.0.1:0), the collision target and the boxes'
# addresses (the ports the processes printed), paths (/etc/vrc -> a temp dir, /opt/vrc/share/vrc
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
  import { dirname, resolve } from "node:path";
  import { parse, parseAllDocuments } from "yaml";
  const [mode, src, out] = process.argv.slice(1);
  // Every machine box the files define (a Deployment or service whose program is machinebox),
  // and the planner robot list (k8s: the vrc-robots ConfigMap; compose: the file mounted at
  // /etc/vrc/robots/robots.yaml).
  let boxes, list;
  if (mode === "k8s") {
    const objs = parseAllDocuments(readFileSync(src, "utf8")).map((d) => d.toJS()).filter(Boolean);
    boxes = objs.filter((o) => o.kind === "Deployment" && o.spec.template.spec.containers[0].command[0] === "machinebox").map((o) => o.metadata.name);
    list = objs.find((o) => o.kind === "ConfigMap" && o.metadata.name.startsWith("vrc-robots")).data["robots.yaml"];
  } else {
    const services = parse(readFileSync(src, "utf8")).services;
    boxes = Object.keys(services).filter((n) => (services[n].command || [])[0] === "machinebox");
    const mount = (services.planner.volumes || []).map((v) => (typeof v === "string" ? v.split(":") : [v.source, v.target]))
      .find((v) => v[1] === "/etc/vrc/robots/robots.yaml");
    if (!mount) throw new Error("planner: nothing mounted at /etc/vrc/robots/robots.yaml");
    list = readFileSync(resolve(dirname(src), mount[0]), "utf8");
  }
  writeFileSync(`${out}/boxes`, boxes.join("\n") + "\n");
  writeFileSync(`${out}/robots.yaml`, list);
  for (const name of ["collisiond", "planner", ...boxes]) {
    let args;
    if (mode === "k8s") {
      const objs = parseAllDocuments(readFileSync(src, "utf8")).map((d) => d.toJS()).filter(Boolean);
      const c = objs.find((o) => o.kind === "Deployment" && o.metadata.name === name).spec.template.spec.containers[0];
      const program = boxes.includes(name) ? "machinebox" : name;
      if (c.command[0] !== program) throw new Error(`${name}: command ${c.command}`);
      args = c.args;
      const env = (c.env || []).filter((e) => e.value !== undefined).map((e) => `${e.name}=${e.value}`);
      writeFileSync(`${out}/${name}.env`, env.join("\n") + (env.length ? "\n" : ""));
    } else {
      const cmd = parse(readFileSync(src, "utf8")).services[name].command;
      const program = boxes.includes(name) ? "machinebox" : name;
      if (cmd[0] !== program) throw new Error(`${name}: command ${cmd}`);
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
mapfile -t boxes <"$TMP/boxes"
if [ "${#boxes[@]}" -lt 1 ]; then echo "smoke: no machine box in $SRC"; exit 1; fi

tls=()   # hmi's flags: the operator's certificate, when the services run TLS
if grep -q '^--tls-cert=' "$TMP/collisiond.args"; then
  certs="$TMP/certs"
  bash "$ROOT/scripts/make-certs.sh" "$certs" || { echo "smoke: make-certs.sh failed"; exit 1; }
  # k8s: each box's own Secret; here each holds the machinebox identity's certificate.
  for n in collisiond planner operator "${boxes[@]}"; do
    id=$n
    [[ " ${boxes[*]} " == *" $n "* ]] && id=machinebox
    mkdir -p "$etc/tls/$n"
    cp "$certs/$id.pem" "$etc/tls/$n/tls.crt"
    cp "$certs/$id.key" "$etc/tls/$n/tls.key"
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
    -e 's|^--can-log=.*|--can-log='"$TMP/$name"'.candump|' "$@" "$TMP/$name.args"
}
# start NAME ARGS...: runs NAME's program (a box: machinebox), waits for "PROGRAM listening on
# HOST:PORT", sets PORT.
start() {
  local name="$1"
  shift
  local program=$name env=()
  [[ " ${boxes[*]} " == *" $name "* ]] && program=machinebox
  mapfile -t env < <(sed -e "s|/etc/vrc|$etc|g" -e "s|/opt/vrc/share/vrc|$SHARE|g" "$TMP/$name.env")
  env VRC_DATA_DIR="$SHARE" "${env[@]}" "$BIN/$program" "$@" >"$TMP/$name.out" 2>"$TMP/$name.err" &
  pids+=($!)
  local pid=$!
  for _ in $(seq 1 300); do
    PORT=$(sed -n "s/^$program listening on .*:\([0-9]*\)$/\1/p" "$TMP/$name.out")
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
# Every box, and the planner's robot list laid out where it is mounted with each robot's box
# address (SERVICE.vrc.svc.cluster.local:PORT or SERVICE:PORT) replaced by that box's port here.
list_sed=(-e "s|/opt/vrc/share/vrc|$SHARE|g")
for b in "${boxes[@]}"; do
  mapfile -t a < <(args "$b")
  start "$b" "${a[@]}" || exit 1
  list_sed+=(-e "s|^\( *machinebox: *\)$b[.:][^ ]*\$|\1127.0.0.1:$PORT|")
done
mkdir -p "$etc/robots"
sed "${list_sed[@]}" "$TMP/robots.yaml" >"$etc/robots/robots.yaml"
for b in "${boxes[@]}"; do
  grep -q "machinebox: *$b[.:]" "$etc/robots/robots.yaml" && { echo "smoke: $b's address not rewritten in the robot list"; exit 1; }
done
if [ "$(grep -c '^ *machinebox: *127\.0\.0\.1:' "$etc/robots/robots.yaml")" -ne "${#boxes[@]}" ]; then
  echo "smoke: the robot list does not name each of the ${#boxes[@]} boxes once:"
  cat "$etc/robots/robots.yaml"
  exit 1
fi
mapfile -t a < <(args planner -e "s|^--collision-target=.*|--collision-target=ipv4:127.0.0.1:$cport|")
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
  for n in collisiond planner "${boxes[@]}"; do
    p=$n
    [[ " ${boxes[*]} " == *" $n "* ]] && p=machinebox
    hport=$(sed -n "s/^$p health on .*:\([0-9]*\)$/\1/p" "$TMP/$n.out")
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
echo "smoke: $MODE args: collisiond, ${boxes[*]} (virtual buses), planner (robot list) started; hmi status: $(tr -s " \n" " " <"$TMP/status.out")$health"
