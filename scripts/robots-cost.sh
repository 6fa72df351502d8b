#!/usr/bin/env bash
# What a second robot costs the planner: start time (exec to "listening on", wall clock and the
# process's CPU time, user + system, which other load on the machine disturbs less) and resident
# memory (VmRSS once listening, VmHWM its peak) of `planner --collision none` serving
#   flags     the bundled arm from the single-robot flags (no --robots)
#   list-1    a --robots list of the bundled arm
#   list-2    the bundled arm twice (two names: two sessions, two in-process checkers)
#   arm+panda the bundled arm and MoveIt's Panda with its SRDF (when ../shared/robots has it)
# Each start is repeated RUNS times (default 5); the medians are printed.
#   bash scripts/robots-cost.sh [BUILD_DIR] [RUNS]
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:-$here/build}" && pwd)"
runs="${2:-5}"
bin="$build/bin"
share="$build/share/vrc"
arm="$share/robots/powercube6/powercube6.urdf"
panda_dir="$here/../shared/robots"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

entry() {  # name
  printf -- '- name: %s\n  urdf: %s\n  tip_link: tool\n  tcp: {xyz: [0, 0, 0.095], rpy: [3.141592653589793, 0, 0]}\n' "$1" "$arm"
}
entry arm_left >"$tmp/list-1.yaml"
{ entry arm_left; entry arm_right; } >"$tmp/list-2.yaml"
cases=(flags list-1 list-2)
if [[ -f "$panda_dir/moveit_resources_panda_description/urdf/panda.urdf" ]]; then
  { entry arm_left
    printf -- '- name: panda\n  urdf: %s\n  srdf: %s\n  group: panda_arm\n  package_path: %s\n' \
      "$panda_dir/moveit_resources_panda_description/urdf/panda.urdf" \
      "$panda_dir/moveit_resources_panda_moveit_config/config/panda.srdf" "$panda_dir"
  } >"$tmp/arm+panda.yaml"
  cases+=(arm+panda)
fi

median() { sort -n | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }

tck=$(getconf CLK_TCK)

# One start: prints "seconds rss_kb hwm_kb cpu_seconds".
start_once() {  # case
  local args=(--plaintext --listen 127.0.0.1:0 --metrics-listen none --collision none)
  [[ "$1" != flags ]] && args+=(--robots "$tmp/$1.yaml")
  local out="$tmp/out" t0 t1 pid
  : >"$out"
  t0=$(date +%s.%N)
  "$bin/planner" "${args[@]}" >"$out" 2>"$tmp/err" &
  pid=$!
  until grep -q "listening on" "$out"; do
    kill -0 "$pid" 2>/dev/null || { echo "planner ($1) exited before listening:" >&2; cat "$tmp/err" >&2; exit 1; }
    sleep 0.005
  done
  t1=$(date +%s.%N)
  local rss hwm
  rss=$(awk '/^VmRSS/ {print $2}' "/proc/$pid/status")
  hwm=$(awk '/^VmHWM/ {print $2}' "/proc/$pid/status")
  # utime and stime: fields 14 and 15 of /proc/PID/stat, after the ")" that ends the name.
  local cpu
  cpu=$(sed 's/.*) //' "/proc/$pid/stat" | awk -v t="$tck" '{print ($12 + $13) / t}')
  kill -TERM "$pid"
  wait "$pid" || true
  echo "$(echo "$t1 - $t0" | bc -l) $rss $hwm $cpu"
}

printf '%-10s %10s %10s %10s %10s\n' case start_s cpu_s rss_MiB peak_MiB
for c in "${cases[@]}"; do
  : >"$tmp/runs"
  for ((i = 0; i < runs; i++)); do start_once "$c" >>"$tmp/runs"; done
  s=$(awk '{print $1}' "$tmp/runs" | median)
  r=$(awk '{print $2}' "$tmp/runs" | median)
  h=$(awk '{print $3}' "$tmp/runs" | median)
  u=$(awk '{print $4}' "$tmp/runs" | median)
  printf '%-10s %10.3f %10.2f %10.1f %10.1f\n' "$c" "$s" "$u" "$(echo "$r / 1024" | bc -l)" \
    "$(echo "$h / 1024" | bc -l)"
done
