#!/usr/bin/env bash
# The compose stack for real, with Debian's podman-compose (1.0.3): REPLICAS collisiond
# containers, the planner balancing over them by DNS, a machine box on the virtual bus and
# Prometheus scraping all of them; then, from hmi containers on the stack's network:
#   - hmi status sees the planner and the pods SERVING with one model hash;
#   - PLANS RRT plans go through the planner and the pods, and every replica checked
#     configurations (read back from Prometheus: vrc_collisiond_configurations_total by instance);
#   - hmi move executes a PTP on the box, whose candump log lands in the `candump` volume;
#   - Prometheus's HTTP API reports `up` == 1 for every target (REPLICAS collisiond found by
#     dns_sd_configs, planner, machinebox, prometheus) and the rules are loaded.
# Grafana and the nginx front are not started: their images come from a registry this machine
# cannot reach, and Debian 12 has no grafana package (printed when skipped). Prometheus is
# Debian's package in a local image (live/prometheus.Containerfile). See live/compose.live.yml.
#
# Usage: deploy/compose/run-live.sh [REPLICAS [PLANS]]   (defaults 4 and 4)
#   Each plan makes a fixed number of round-robin picks (its unary calls, then one CheckStream that
#   carries all its checks), so with sequential plans and REPLICAS dividing that number every
#   stream lands on the same pod: with 3 replicas the 4 plans all streamed to one pod (seen here;
#   the check below then fails, correctly: the load is not spread). 2 and 4 replicas cover all.
#   --keep (first argument): leave the stack running (stop it with the printed command).
# Needs root, the image vrc:latest (deploy/image/build.sh; built here when missing) and the base
# localhost/debian-base:bookworm it makes. Takes about 2 minutes once the images exist.
# Exit status: 0 when every check passed.
set -uo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
keep=0
if [ "${1:-}" = "--keep" ]; then keep=1; shift; fi
REPLICAS="${1:-4}"
PLANS="${2:-4}"
IMAGE="${VRC_IMAGE:-vrc:latest}"
BASE_IMAGE="${VRC_BASE_IMAGE:-localhost/debian-base:bookworm}"
PROM_IMAGE=localhost/vrc-prometheus:debian
PROJECT=vrc-live
NET="${PROJECT}_default"
export CONTAINERS_CONF="$ROOT/deploy/image/containers.conf"   # ulimits, runc (see there)
export VRC_COLLISIOND_REPLICAS="$REPLICAS"
case "$REPLICAS$PLANS" in *[!0-9]*) echo "run-live.sh: REPLICAS and PLANS are numbers" >&2; exit 2 ;; esac
if [ "$REPLICAS" -lt 1 ] || [ "$PLANS" -lt 1 ]; then
  echo "run-live.sh: REPLICAS ($REPLICAS) and PLANS ($PLANS) must be >= 1" >&2
  exit 2
fi
. "$ROOT/deploy/image/checks.sh"

if [ "$(id -u)" -ne 0 ]; then echo "run-live.sh: needs root (rootful podman)" >&2; exit 2; fi
for t in podman podman-compose curl; do
  command -v "$t" >/dev/null || { echo "run-live.sh: missing $t (deploy/image/build.sh installs podman, podman-compose)" >&2; exit 2; }
done
if ! podman image exists "$IMAGE"; then
  step "no $IMAGE: deploy/image/build.sh --no-smoke"
  bash "$ROOT/deploy/image/build.sh" --no-smoke || exit 1
fi
if ! podman image exists "$PROM_IMAGE"; then
  step "building $PROM_IMAGE (Debian's prometheus on $BASE_IMAGE)"
  podman build --ulimit nofile=1024:1024 --ulimit nproc=1024:1024 --build-arg BASE="$BASE_IMAGE" \
    -t "$PROM_IMAGE" -f "$HERE/live/prometheus.Containerfile" "$HERE/live" >/dev/null || exit 1
fi

# --cgroup-parent=/: with the cgroupfs manager on this host's cgroup v1, podman puts every
# container under /libpod_parent (cpu.shares 1024), so the whole stack competed for CPU with the
# host's other processes (other engineers' compiles) as if it were ONE process: plans took 10x
# their CPU time in wall time and the box missed 180 cycles, faulted (watchdog) and let a move
# time out. Under / each container weighs like one process, the box 4x (cpu_shares: 4096).
compose() {
  podman-compose -p "$PROJECT" -f "$HERE/docker-compose.yml" -f "$HERE/live/compose.live.yml" \
    --podman-run-args=--cgroup-parent=/ "$@"
}
# podman-compose 1.0.3's down leaves the network behind: remove it too.
down() { compose down -v >/dev/null 2>&1; podman network rm -f "$NET" >/dev/null 2>&1; }
if [ "$keep" -eq 0 ]; then trap down EXIT; fi
down   # a stack left over from a --keep run

step "podman-compose up: $REPLICAS collisiond, machinebox-arm-left/-right, planner, prometheus"
echo "note grafana and nginx skipped: grafana/grafana and nginx images need a registry this machine cannot reach, and Debian 12 packages no Grafana"
if ! compose up -d collisiond machinebox-arm-left machinebox-arm-right planner prometheus >"/tmp/$PROJECT-up.log" 2>&1; then
  tail -20 "/tmp/$PROJECT-up.log"
  fail "podman-compose up (log /tmp/$PROJECT-up.log)"
  exit 1
fi
pass "podman-compose up -d ($(podman ps --filter "label=com.docker.compose.project=$PROJECT" -q | wc -l) containers)"
n="$(podman ps --filter "label=com.docker.compose.project=$PROJECT" \
  --filter "label=com.docker.compose.service=collisiond" -q | wc -l)"
[ "$n" -eq "$REPLICAS" ] && pass "$n collisiond replicas running" || fail "$n collisiond replicas running, want $REPLICAS"

hmi() { podman run --rm --network "$NET" "$IMAGE" hmi "$@"; }
# The planner exits 1 until every pod answers (restart: on-failure brings it back), so wait for
# `hmi status` to see everything SERVING.
step "waiting for hmi status (planner and pods SERVING)"
until=$((SECONDS + 120))
ok=0
while [ $SECONDS -lt $until ]; do
  if out="$(hmi status --planner planner:50052 --collisiond dns:///collisiond:50051 2>&1)"; then ok=1; break; fi
  sleep 2
done
if [ "$ok" -eq 1 ]; then
  pass "hmi status --planner planner:50052 --collisiond dns:///collisiond:50051: $(tr '\n' ' ' <<<"$out" | cut -c1-260)"
else
  fail "stack not SERVING within 120 s: $out"
  podman logs --tail 5 "${PROJECT}_planner_1" 2>&1 | sed 's/^/  planner: /'
fi
restarts="$(podman inspect "${PROJECT}_planner_1" --format '{{.RestartCount}}' 2>/dev/null)"
echo "note planner restarts before the pods answered: ${restarts:-?}"

step "one move on the box, then $PLANS RRT plans through the planner (collision checks on the pods)"
# The move first, on an idle machine: while RRT plans saturate both cores the box's 25 ms cycle
# has been seen to stall past the simulated modules' 100 ms watchdog here (see the notes below).
if out="$(hmi move --planner planner:50052 --scenario pick-place --type ptp \
  --goal-joints 1.5707963267948966,0,0,0,0,0 2>&1)"; then
  pass "hmi move (PTP executed on the box): $(grep -m1 '^executed' <<<"$out" | cut -c1-200)"
else
  fail "hmi move: $out"
fi
planned=0
for s in $(seq 1 "$PLANS"); do
  if out="$(hmi plan --planner planner:50052 --scenario pick-place --type rrt --seed "$s" 2>&1)"; then
    planned=$((planned + 1))
  else
    echo "  plan seed $s: $(tail -2 <<<"$out")"
  fi
done
[ "$planned" -eq "$PLANS" ] && pass "$planned of $PLANS RRT plans via the planner" \
  || fail "$planned of $PLANS RRT plans via the planner"
log="$(podman volume inspect "${PROJECT}_candump" --format '{{.Mountpoint}}' 2>/dev/null)/box.candump"
frames="$(wc -l <"$log" 2>/dev/null || echo 0)"
[ "$frames" -gt 0 ] && pass "candump volume: $frames frames in box.candump" || fail "no frames in $log"

# --- Prometheus ------------------------------------------------------------------------------------
step "Prometheus (127.0.0.1:9090): up of every target, the replicas' checks"
prom="http://127.0.0.1:9090"
query() {  # query PROMQL: prints "metric-labels value" lines of an instant query
  curl -fsS --max-time 5 "$prom/api/v1/query" --data-urlencode "query=$1" 2>/dev/null |
    python3 -c 'import json,sys
d = json.load(sys.stdin)
for r in d["data"]["result"]:
    m = r["metric"]
    print(m.get("job", "-"), m.get("instance", "-"), r["value"][1])'
}
# dns_sd_configs refreshes every 10 s and scrapes every 5 s: give it a few rounds.
want=$((REPLICAS + 4))
until=$((SECONDS + 60))
while [ $SECONDS -lt $until ]; do
  up="$(query 'up')"
  if [ "$(awk '$3 == 1' <<<"$up" | wc -l)" -ge "$want" ]; then break; fi
  sleep 3
done
echo "$up" | sed 's/^/  up /'
for job in collisiond planner machinebox prometheus; do
  n_up="$(awk -v j="$job" '$1 == j && $3 == 1' <<<"$up" | wc -l)"
  n_all="$(awk -v j="$job" '$1 == j' <<<"$up" | wc -l)"
  w=1
  [ "$job" = collisiond ] && w="$REPLICAS"
  [ "$n_up" -eq "$w" ] && [ "$n_all" -eq "$w" ] && pass "up{job=\"$job\"}: $n_up of $w targets up" \
    || fail "up{job=\"$job\"}: $n_up up of $n_all targets, want $w"
done
# Every replica answered the planner: its round_robin over the DNS name reached each. Counted over
# the methods only the planner sends (FindContact per plan, CheckStream messages), not
# GetModelInfo (hmi status asks that too). Configurations per replica are printed: every plan's
# checks ride one CheckStream on one pod, so how evenly they spread depends on which pod each
# plan's stream picked (see the REPLICAS note at the top).
sleep 6   # one more scrape after the plans
answered="$(query 'sum by (job, instance) (vrc_collisiond_queries_total{method!="GetModelInfo"})')"
echo "$answered" | sed 's/^/  planner calls answered /'
busy="$(awk '$3 > 0' <<<"$answered" | wc -l)"
[ "$busy" -eq "$REPLICAS" ] && pass "all $REPLICAS replicas answered the planner's calls (Prometheus: vrc_collisiond_queries_total by instance)" \
  || fail "$busy of $REPLICAS replicas answered the planner's calls"
checked="$(query 'sum by (job, instance) (vrc_collisiond_configurations_total)')"
echo "$checked" | sed 's/^/  configurations checked /'
streamed="$(awk '$3 > 0' <<<"$checked" | wc -l)"
echo "note $streamed of $REPLICAS replicas carried plan streams (configurations > 0)"
rules="$(curl -fsS --max-time 5 "$prom/api/v1/rules" | python3 -c 'import json,sys
g = json.load(sys.stdin)["data"]["groups"]
print(len(g), sum(len(x["rules"]) for x in g))' 2>/dev/null)"
read -r groups nrules <<<"${rules:-0 0}"
[ "$nrules" -gt 0 ] && pass "Prometheus loaded $nrules rules in $groups groups (deploy/prometheus/rules)" \
  || fail "Prometheus loaded no rules"
plans="$(query 'sum(vrc_planner_plans_total)' | awk '{print $3}')"
echo "note Prometheus: vrc_planner_plans_total = ${plans:-none}"
box="$(for m in missed_cycles faults watchdog_trips; do echo "$m=$(query "vrc_machinebox_${m}_total" | awk '{print $3}')"; done | tr '\n' ' ')"
echo "note Prometheus: machine box $box(cycles missed while the plans saturated the cores)"

if [ "$keep" -eq 1 ]; then
  echo "stack left running; stop it with: CONTAINERS_CONF=$CONTAINERS_CONF podman-compose -p $PROJECT -f $HERE/docker-compose.yml -f $HERE/live/compose.live.yml down -v; podman network rm $NET"
fi
echo "compose-live: $((checks - failed)) passed, $failed failed ($((SECONDS - t0)) s)"
[ "$failed" -eq 0 ]
