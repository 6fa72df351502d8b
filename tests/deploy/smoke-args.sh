#!/usr/bin/env bash
# Runs the real binaries with the arguments the rendered Kubernetes manifests (or the compose
# file) give them, on loopback, with the ConfigMaps laid out as the pods mount them: proves that
# every flag exists, that the mounted robot and scenario load, that the planner accepts the pods'
# model hash and that `hmi status` sees every service healthy.
# Usage: smoke-args.sh k8s RENDERED.yaml BIN_DIR SHARE_DIR   |   smoke-args.sh compose FILE BIN_DIR SHARE_DIR
# Changed for loopback: listen addresses (127.0.0.1:0), the collision target and machine box
# address (the ports the processes printed), paths (/etc/vrc -> a temp dir, /opt/vrc/share/vrc
# -> SHARE_DIR) and --can socketcan:can0 -> --can virtual (this machine has no AF_CAN).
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

# args NAME [extra sed expressions...]: the program's args, rewritten for loopback.
args() {
  local name="$1"
  shift
  sed -e 's|^--listen=.*|--listen=127.0.0.1:0|' -e 's|^--metrics-listen=.*|--metrics-listen=127.0.0.1:0|' \
    -e "s|/etc/vrc|$etc|g" -e "s|/opt/vrc/share/vrc|$SHARE|g" -e 's|^--can=socketcan:.*|--can=virtual|' \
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
if ! "$BIN/hmi" status --planner "127.0.0.1:$pport" --collisiond "ipv4:127.0.0.1:$cport" >"$TMP/status.out" 2>&1; then
  echo "smoke: hmi status failed:"
  cat "$TMP/status.out"
  exit 1
fi
echo "smoke: $MODE args: collisiond, machinebox (virtual bus), planner started; hmi status: $(tr -s " \n" " " <"$TMP/status.out")"
