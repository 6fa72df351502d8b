#!/usr/bin/env bash
# Two arms doing pick and place in one cell at the same time, on loopback (plaintext): one
# collisiond pod started with no robot (--robot none: the planner sends it both arms' model), two
# machine boxes each driving a simulated PowerCube arm on its own virtual CAN bus (logged to
# OUT/two-arms-{left,right}.candump), one planner serving both arms from
# data/cells/shared-table.yaml (both in the cell `table`, 0.9 m apart facing each other), and two
# hmi moves at once per leg. Each arm runs the Pick & Place scenario in its own base frame: from
# A (where both boxes start) to B and back to A, both arms at the same time. The planner checks
# each trajectory against the other arm's running one before its box moves; with --wait-for-cell
# an arm whose motion would touch the other's waits for it instead of being refused.
# Usage: scripts/demo-two-arms.sh [BIN] (default build/bin; the binaries must be built, and
# BIN/../share/vrc holds the installed data). Services pick free ports; logs go to out/ (or
# $VRC_DEMO_OUT). Exit 0 when every move of both arms executed.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-build/bin}
share=$bin/../share/vrc
out=${VRC_DEMO_OUT:-out}
mkdir -p "$out"
demo_name=demo-two-arms
# shellcheck source=scripts/services.sh
. scripts/services.sh

# A and B of data/scenarios/pick-place.yaml, in each arm's own frame.
A=1.5707963267948966,0.5226,1.2266,0,1.3923926535897935,0
B=-1.5707963267948966,0.2283,1.4949,0,1.4183926535897933,0

start two-arms-pod "$bin/collisiond" --plaintext --listen 127.0.0.1:0 --metrics-listen none \
  --robot none
pod=$address
boxes=()
for arm in left right; do
  rm -f "$out/two-arms-$arm.candump"
  start "two-arms-box-$arm" "$bin/machinebox" --plaintext --listen 127.0.0.1:0 \
    --metrics-listen none --can virtual --can-log "$out/two-arms-$arm.candump" --initial-joints "$A"
  boxes+=("$address")
done
# The cell's list with these boxes and absolute robot paths.
sed -e "s|127.0.0.1:50071|${boxes[0]}|" -e "s|127.0.0.1:50072|${boxes[1]}|" \
  -e "s|\.\./robots/|$(cd "$share" && pwd)/robots/|" "$share/cells/shared-table.yaml" \
  >"$out/two-arms.yaml"
start two-arms-planner "$bin/planner" --plaintext --listen 127.0.0.1:0 --metrics-listen none \
  --robots "$out/two-arms.yaml" --collision batch --collision-target "ipv4:$pod"
planner=$address
echo "== pod $pod (no robot preloaded), planner $planner, boxes ${boxes[0]} (arm_left) and ${boxes[1]} (arm_right)"
"$bin/hmi" status --plaintext --planner "$planner"
# A plan per arm first (not executed): the pod receives and builds the arms' model and the scene's
# checker now, while both arms stand still; a build during a motion competes with the boxes'
# cycles for this machine's cores.
for arm in arm_left arm_right; do
  "$bin/hmi" plan --plaintext --planner "$planner" --robot-name "$arm" --scenario pick-place \
    --start-joints "$A" --goal-joints "$B" --quiet >/dev/null
done

# leg NAME GOAL: both arms move to GOAL at once; fails when either does.
leg() {
  local name=$1 goal=$2 failed=0 arm
  echo
  echo "== $name: both arms at the same time"
  local t0
  t0=$(date +%s%N)
  for arm in arm_left arm_right; do
    "$bin/hmi" move --plaintext --planner "$planner" --robot-name "$arm" --scenario pick-place \
      --goal-joints "$goal" --wait-for-cell --deadline-s 120 --quiet >"$out/two-arms-$arm.txt" 2>&1 &
    eval "pid_$arm=\$!"
  done
  for arm in arm_left arm_right; do
    eval "wait \$pid_$arm" || failed=1
    sed "s/^/  $arm: /" "$out/two-arms-$arm.txt"
  done
  echo "  both done in $((($(date +%s%N) - t0) / 1000000)) ms"
  return $failed
}
leg "A to B (pick, then carry to the place table)" "$B"
leg "B to A (back to the conveyor)" "$A"
echo
echo "== CAN frames logged: arm_left's bus $(wc -l <"$out/two-arms-left.candump"), arm_right's $(wc -l <"$out/two-arms-right.candump")"
