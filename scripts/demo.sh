#!/usr/bin/env bash
# Installs the dependencies, builds vrc and runs the Pick & Place demo: the bundled PowerCube arm
# plans from A to B around the wall with the box kept level (RRT of the paper's Alg. 1).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
mkdir -p out
echo "== PTP from A to B straight through the workspace (expected to be refused: it hits the wall)"
build/bin/hmi plan --local --scenario pick-place --type ptp --quiet || true
echo
echo "== RRT from A to B, carried box kept level (Con=1)"
build/bin/hmi plan --local --scenario pick-place --type rrt --constraint horizontal --seed 4 \
  --out out/pick-place-rrt.json
echo
echo "trajectory written to out/pick-place-rrt.json"
