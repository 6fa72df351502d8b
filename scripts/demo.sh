#!/usr/bin/env bash
# Installs the dependencies, builds vrc and runs the Pick & Place demo on loopback: two collisiond
# pods, a planner that checks collisions on them (batch variant, round robin), and the hmi that
# asks the planner. The bundled PowerCube arm plans from A to B around the wall with the box kept
# level (RRT of the paper's Alg. 1). Services pick free ports; logs go to out/.
set -euo pipefail
cd "$(dirname "$0")/.."
[ "${VRC_DEMO_SKIP_BUILD:-}" = 1 ] || bash scripts/build.sh
mkdir -p out
bin=build/bin
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
}
trap cleanup EXIT

# start NAME ARGS...: runs a server in the background and sets $address to the HOST:PORT it
# printed ("NAME listening on HOST:PORT").
start() {
  local name=$1
  shift
  "$@" >"out/$name.out" 2>"out/$name.log" &
  pids+=($!)
  for _ in $(seq 1 300); do
    address=$(sed -n 's/.* listening on //p' "out/$name.out" | head -n1)
    if [ -n "$address" ]; then return 0; fi
    if ! kill -0 "${pids[-1]}" 2>/dev/null; then break; fi
    sleep 0.1
  done
  echo "demo: $name did not start; its log:" >&2
  cat "out/$name.log" >&2
  exit 1
}

start collisiond-1 "$bin/collisiond" --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0
pod1=$address
start collisiond-2 "$bin/collisiond" --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0
pod2=$address
pods="ipv4:$pod1,$pod2"
start planner "$bin/planner" --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0 \
  --collision batch --collision-target "$pods"
planner=$address
echo "== services: collisiond pods at $pod1 and $pod2, planner at $planner"
"$bin/hmi" status --planner "$planner" --collisiond "$pods"
echo
echo "== PTP from A to B straight through the workspace (expected to be refused: it hits the wall)"
"$bin/hmi" plan --planner "$planner" --scenario pick-place --type ptp --quiet || true
echo
echo "== RRT from A to B, carried box kept level (Con=1), collision checks on the pods"
"$bin/hmi" plan --planner "$planner" --scenario pick-place --type rrt --constraint horizontal \
  --seed 4 --out out/pick-place-rrt.json
echo
echo "trajectory written to out/pick-place-rrt.json; service logs in out/"
