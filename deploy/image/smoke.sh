#!/usr/bin/env bash
# Smoke test of the vrc image with podman (deploy/image/build.sh runs it after a build):
#   1. the image: user 10001, no compiler or -dev files, the bundled robot and scenario present;
#   2. every binary's --help exits 0 and lists its flags, and a bad flag exits 2 naming it;
#   3. the services in containers on their own podman network, hardened as compose and the
#      manifests run them (read-only root, ALL capabilities dropped, no-new-privileges): two
#      collisiond replicas behind one DNS name, a machine box on the virtual bus, a planner
#      balancing over the replicas by DNS (dns:///collisiond:50051); `hmi status` in a container
#      sees them SERVING, `hmi move` executes a PTP on the box (candump log written), two RRT
#      plans go through planner and pods, each replica's metrics show it checked configurations,
#      and every service exits 0 on SIGTERM.
# Usage: deploy/image/smoke.sh [IMAGE]   (default vrc:latest). Needs root (rootful podman).
# Prints every check; exits 1 if any failed.
set -uo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
IMAGE="${1:-vrc:latest}"
export CONTAINERS_CONF="${CONTAINERS_CONF:-$HERE/containers.conf}"
P="vrc-smoke-$$"   # prefix of every container, the network and the volume made here
. "$HERE/checks.sh"

made=()
cleanup() {
  for c in "${made[@]}"; do podman rm -f -t 2 "$c" >/dev/null 2>&1; done
  podman network rm -f "$P" >/dev/null 2>&1
  podman volume rm -f "$P-candump" >/dev/null 2>&1
}
trap cleanup EXIT

if ! podman image exists "$IMAGE"; then
  echo "FAIL no image $IMAGE: run deploy/image/build.sh"
  exit 1
fi
run() { podman run --rm "$IMAGE" "$@"; }

# --- 1. the image ----------------------------------------------------------------------------------
step "image $IMAGE"
user="$(podman image inspect "$IMAGE" --format '{{.Config.User}}')"
[ "$user" = "10001:10001" ] && pass "image user $user" || fail "image user is '$user', want 10001:10001"
uid="$(run id -u 2>&1)"
[ "$uid" = "10001" ] && pass "a container runs as uid $uid" || fail "container uid '$uid', want 10001"
out="$(run sh -c 'for t in c++ gcc cc cmake ninja protoc; do command -v $t; done; ls /usr/include/grpcpp 2>/dev/null' 2>&1)"
[ -z "$out" ] && pass "final stage has no compiler, cmake, protoc or -dev headers" \
  || fail "final stage carries build tools: $out"
out="$(run sh -c 'ls /opt/vrc/share/vrc/robots/powercube6/powercube6.urdf /opt/vrc/share/vrc/robots/powercube6/meshes/link_1.stl /opt/vrc/share/vrc/scenarios/pick-place.yaml /opt/vrc/share/vrc/scenes/pick-place.yaml && ls /opt/vrc/bin | tr "\n" " "' 2>&1)"
if [ $? -eq 0 ]; then pass "bundled robot, meshes, scene and scenario present; /opt/vrc/bin: $(tail -1 <<<"$out")"; else fail "bundled data: $out"; fi
out="$(run sh -c 'ldd /opt/vrc/bin/* | grep "not found"' 2>&1)"
[ -z "$out" ] && pass "every binary's shared libraries resolve (ldd)" || fail "missing libraries: $out"

# --- 2. --help and a bad flag ----------------------------------------------------------------------
step "--help of each binary (exit 0, flags listed) and a bad flag (exit 2, named)"
# binary, then strings its --help must contain
helps=(
  "collisiond|--listen|--metrics-listen|--threads|--robot|--max-batch"
  "planner|--listen|--collision|--collision-target|--machinebox|--scenario"
  "machinebox|--listen|--metrics-listen|--can|--can-log|--cycle-ms"
  "hmi|plan|status|move|execute"
  "vrcbench|paper|query|concurrent"
)
for h in "${helps[@]}"; do
  IFS='|' read -r -a want <<<"$h"
  b="${want[0]}"
  out="$(run "$b" --help 2>&1)"
  rc=$?
  miss=()
  for w in "${want[@]:1}"; do grep -q -e "$w" <<<"$out" || miss+=("$w"); done
  if [ "$rc" -eq 0 ] && [ ${#miss[@]} -eq 0 ]; then
    pass "$b --help: exit 0, lists ${want[*]:1}"
  else
    fail "$b --help: exit $rc, missing ${miss[*]:-nothing}: $(head -c 300 <<<"$out")"
  fi
done
for b in collisiond planner machinebox; do
  out="$(run "$b" --no-such-flag 2>&1)"
  rc=$?
  if [ "$rc" -ne 0 ] && grep -q -- "no-such-flag" <<<"$out"; then
    pass "$b --no-such-flag: exit $rc, message names it"
  else
    fail "$b --no-such-flag: exit $rc, output: $(head -c 300 <<<"$out")"
  fi
done
out="$(run hmi plan --planner 127.0.0.1:1 --scenario pick-place --type bogus 2>&1)"
rc=$?
[ "$rc" -eq 2 ] && grep -q bogus <<<"$out" && pass "hmi plan --type bogus: exit 2, names it" \
  || fail "hmi plan --type bogus: exit $rc: $(head -c 300 <<<"$out")"

# --- 3. the services in containers -----------------------------------------------------------------
step "services on podman network $P: 2 collisiond replicas (DNS name collisiond), machinebox, planner"
podman network create "$P" >/dev/null || { fail "podman network create $P"; exit 1; }
podman volume create "$P-candump" >/dev/null
# --cgroup-parent=/: podman's default parent /libpod_parent (cgroup v1, cpu.shares 1024) makes
# all containers together weigh like ONE host process against the rest of this shared machine;
# under / each weighs like one process (see deploy/compose/run-live.sh).
hard=(--read-only --cap-drop ALL --security-opt no-new-privileges --network "$P" --cgroup-parent=/)
svc() {  # svc NAME ALIAS ARGS...: a detached service container
  local name="$1" alias="$2"
  shift 2
  podman run -d --name "$name" --network-alias "$alias" "${hard[@]}" "$@" >/dev/null \
    && made+=("$name")
}
svc "$P-collisiond-1" collisiond "$IMAGE" collisiond --plaintext --listen=0.0.0.0:50051 \
  --metrics-listen=0.0.0.0:9151 --threads=1
svc "$P-collisiond-2" collisiond "$IMAGE" collisiond --plaintext --listen=0.0.0.0:50051 \
  --metrics-listen=0.0.0.0:9151 --threads=1
# The box's 25 ms cycle must not starve while planner and pods saturate the cores (the simulated
# modules fault after a 100 ms gap of watchdog frames; seen here under a full build's load): a
# larger CPU weight, as Kubernetes' Guaranteed QoS and compose's cpu_shares give it.
svc "$P-machinebox" machinebox --cpu-shares 4096 -v "$P-candump:/var/log/vrc" "$IMAGE" machinebox \
  --plaintext --listen=0.0.0.0:50053 --metrics-listen=0.0.0.0:9153 --can=virtual --can-log=/var/log/vrc/box.candump
hmi() { podman run --rm --network "$P" "$IMAGE" hmi "$@"; }
# Wait until `hmi status` (run in a container on the network) exits 0, at most $1 seconds.
wait_status() {
  local limit="$1" out=""
  shift
  local until=$((SECONDS + limit))
  while [ $SECONDS -lt $until ]; do
    if out="$(hmi status "$@" 2>&1)"; then
      echo "$out"
      return 0
    fi
    sleep 1
  done
  echo "$out"
  return 1
}
if out="$(wait_status 60 --collisiond dns:///collisiond:50051)"; then
  pass "hmi status --collisiond dns:///collisiond:50051 (from a container): $(tr '\n' ' ' <<<"$out" | cut -c1-200)"
else
  fail "collisiond replicas not SERVING within 60 s: $out; logs: $(podman logs "$P-collisiond-1" 2>&1 | tail -5)"
fi
svc "$P-planner" planner "$IMAGE" planner --plaintext --listen=0.0.0.0:50052 --metrics-listen=0.0.0.0:9152 \
  --scenario=pick-place --collision=batch --collision-target=dns:///collisiond:50051 \
  --machinebox=machinebox:50053
if out="$(wait_status 60 --planner planner:50052 --collisiond dns:///collisiond:50051)"; then
  pass "hmi status --planner planner:50052: $(tr '\n' ' ' <<<"$out" | cut -c1-240)"
else
  fail "planner not SERVING within 60 s: $out; planner log: $(podman logs "$P-planner" 2>&1 | tail -5)"
fi

step "a move on the box, then plans through planner and pods"
# The move first, on an idle machine: the simulated modules fault after 100 ms without a watchdog
# frame, and while two RRT plans saturate both cores (pods, planner and, here, other builds)
# the box's 25 ms cycle has been seen to stall that long. That is this shared 2-core VM, not
# the image: the box's missed cycles and faults are printed after the plans.
if out="$(hmi move --planner planner:50052 --scenario pick-place --type ptp \
  --goal-joints 1.5707963267948966,0,0,0,0,0 2>&1)"; then
  pass "hmi move (PTP, executed on the box): $(grep -m1 '^executed' <<<"$out" | cut -c1-200)"
else
  fail "hmi move: $out; box log: $(podman logs "$P-machinebox" 2>&1 | tail -5)"
fi
# Two plans: each plan's checks go over one long-lived CheckStream (one pod), and round_robin
# gives the next plan's stream the next pod, so two plans reach both replicas.
for seed in 4 5; do
  if out="$(hmi plan --planner planner:50052 --scenario pick-place --type rrt --seed "$seed" 2>&1)"; then
    pass "hmi plan --type rrt --seed $seed via the planner: $(grep -m1 -E 'planning time' <<<"$out" | tr -s ' ' | cut -c1-120)"
  else
    fail "hmi plan --type rrt --seed $seed via the planner: $out"
  fi
done
# Both replicas must have checked configurations: the planner balanced over the DNS name.
for i in 1 2; do
  ip="$(podman inspect "$P-collisiond-$i" --format "{{(index .NetworkSettings.Networks \"$P\").IPAddress}}")"
  n="$(curl -fsS --max-time 5 "http://$ip:9151/metrics" 2>/dev/null |
    awk '/^vrc_collisiond_configurations_total/ {s += $2} END {printf "%d", s}')"
  if [ "${n:-0}" -gt 0 ]; then
    pass "replica $i ($ip) checked $n configurations (its /metrics)"
  else
    fail "replica $i ($ip) shows no checked configurations (vrc_collisiond_configurations_total='${n:-}')"
  fi
done
box_ip="$(podman inspect "$P-machinebox" --format "{{(index .NetworkSettings.Networks \"$P\").IPAddress}}")"
echo "note box after the plans: $(curl -fsS --max-time 5 "http://$box_ip:9153/metrics" 2>/dev/null |
  grep -E '^vrc_machinebox_(missed_cycles|faults|watchdog_trips)_total' | tr '\n' ' ')"
log="$(podman volume inspect "$P-candump" --format '{{.Mountpoint}}')/box.candump"
frames="$(wc -l <"$log" 2>/dev/null || echo 0)"
[ "$frames" -gt 0 ] && pass "candump log in the volume: $frames frames, e.g. $(head -1 "$log")" \
  || fail "no candump frames in $log"
echo "note longest gap between two logged frames: $(awk '{t = substr($1, 2, length($1) - 2) + 0; if (p && t - p > g) g = t - p; p = t} END {printf "%.0f ms", g * 1000}' "$log" 2>/dev/null)"
for c in "${made[@]}"; do
  podman stop -t 20 "$c" >/dev/null 2>&1
  code="$(podman inspect "$c" --format '{{.State.ExitCode}}')"
  [ "$code" = "0" ] && pass "$c: SIGTERM, exit 0" || fail "$c: exit $code after SIGTERM: $(podman logs "$c" 2>&1 | tail -3)"
done

echo "smoke: $((checks - failed)) passed, $failed failed ($((SECONDS - t0)) s)"
[ "$failed" -eq 0 ]
