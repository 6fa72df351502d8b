#!/usr/bin/env bash
# Installs the dependencies, builds vrc and runs the Pick & Place demo on loopback, the whole
# chain: two collisiond pods, a planner that checks collisions on them (batch variant, round
# robin) and executes on a machine box, the machine box driving a simulated PowerCube arm on a
# virtual CAN bus (every frame logged to out/pick-place.candump), and the hmi that asks the
# planner. The arm starts at home (all joints 0); the hmi moves it to A (two PTP moves from the
# measured home position: the base turns, then the arm goes down), then plans from A to B
# around the wall with the box kept level (RRT of the paper's Alg. 1) and executes it. Services pick free ports; logs go to out/.
# Every connection is mutual TLS: scripts/make-certs.sh makes a CA and one certificate per
# identity in out/certs, each service presents its own and the hmi the operator's, and every
# server enforces deploy/security/authz-policy.yaml. VRC_DEMO_PLAINTEXT=1 runs it in plaintext.
# VRC_DEMO_SKIP_BUILD=1 skips the build; VRC_DEMO_BIN (default build/bin) names the binaries.
set -euo pipefail
cd "$(dirname "$0")/.."
[ "${VRC_DEMO_SKIP_BUILD:-}" = 1 ] || bash scripts/build.sh
mkdir -p out
bin=${VRC_DEMO_BIN:-build/bin}
candump=out/pick-place.candump
rm -f "$candump"
# tls NAME: the transport flags of identity NAME.
if [ "${VRC_DEMO_PLAINTEXT:-}" = 1 ]; then
  tls() { echo --plaintext; }
  policy=()
else
  rm -rf out/certs
  bash scripts/make-certs.sh out/certs
  tls() { echo --tls-cert "out/certs/$1.pem" --tls-key "out/certs/$1.key" --tls-ca out/certs/ca.pem; }
  policy=(--authz-policy deploy/security/authz-policy.yaml)
fi
# shellcheck source=scripts/services.sh
. scripts/services.sh

start collisiond-1 "$bin/collisiond" $(tls collisiond) "${policy[@]}" --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0
pod1=$address
start collisiond-2 "$bin/collisiond" $(tls collisiond) "${policy[@]}" --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0
pod2=$address
pods="ipv4:$pod1,$pod2"
start machinebox "$bin/machinebox" $(tls machinebox) "${policy[@]}" --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0 \
  --can virtual --can-log "$candump"
box=$address
start planner "$bin/planner" $(tls planner) "${policy[@]}" --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0 \
  --collision batch --collision-target "$pods" --machinebox "$box"
planner=$address
echo "== services: collisiond pods at $pod1 and $pod2, planner at $planner, machine box at $box"
"$bin/hmi" status $(tls operator) --planner "$planner" --collisiond "$pods"
echo
echo "== PTP from A to B straight through the workspace (expected to be refused: it hits the wall)"
"$bin/hmi" plan $(tls operator) --planner "$planner" --scenario pick-place --type ptp --quiet || true
echo
# A and B as the scenario names them (data/scenarios/pick-place.yaml).
A=1.5707963267948966,0.5226,1.2266,0,1.3923926535897935,0
# The straight PTP from home to A would hit the gantry beam: the base turns to the conveyor
# first (whole trajectory), then the arm goes down to A (streamed, a setpoint per box cycle).
echo "== the arm is at home: PTP from its measured position, base turned to the conveyor"
"$bin/hmi" move $(tls operator) --planner "$planner" --scenario pick-place --type ptp \
  --goal-joints 1.5707963267948966,0,0,0,0,0 | tee out/move-home.txt
echo
echo "== PTP down to A, streamed to the machine box as setpoints"
"$bin/hmi" move $(tls operator) --planner "$planner" --scenario pick-place --type ptp --goal-joints "$A" \
  --stream | tee out/move-to-a.txt
echo
echo "== RRT from A to B, carried box kept level (Con=1), collision checks on the pods, executed"
"$bin/hmi" move $(tls operator) --planner "$planner" --scenario pick-place --type rrt --constraint horizontal \
  --seed 4 --out out/pick-place-rrt.json | tee out/move-a-to-b.txt
echo
# The report: the numbers of the A -> B move from its "executed on machine box" line.
line=$(grep '^executed on machine box' out/move-a-to-b.txt)
field() { sed -n "s/.*$1.*/\\1/p" <<<"$line"; }
frames=$(wc -l <"$candump")
echo "== report (A -> B)"
echo "plan time:            $(field ' planned in \([0-9.]*\) s') s"
echo "trajectory duration:  $(field ': \([0-9.]*\) s trajectory') s"
echo "cycles played:        $(field ', \([0-9]*\) cycles played')"
echo "max following error:  $(field 'max following error \([0-9.e-]*\)') rad"
echo "CAN frames logged:    $frames (whole demo) in $candump"
echo "plan written to out/pick-place-rrt.json; service logs in out/"
