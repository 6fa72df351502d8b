#!/usr/bin/env bash
# What a second robot costs the planner: start time (exec to "listening on", wall clock and the
# process's CPU time, user + system, which other load on the machine disturbs less) and resident
# memory (VmRSS once listening; after one `hmi plan --scenario pick-place` per bundled arm, whose
# scene each robot's checker then holds; VmHWM the peak) of `planner --collision none` serving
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

# The robots a case's planner serves that plan pick-place ("" : the only robot, by no name).
declare -A arms=([flags]="-" [list-1]="arm_left" [list-2]="arm_left arm_right" [arm+panda]="")

# One start: prints "seconds rss_kb hwm_kb cpu_seconds rss_after_plans_kb" (the last "nan" when
# the case has no arm to plan for).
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
  local planned=nan address name
  address=$(grep -o "listening on .*" "$out" | cut -d' ' -f3)
  if [[ -n "${arms[$1]}" ]]; then
    for name in ${arms[$1]}; do
      local named=(--robot-name "$name")
      [[ "$name" == - ]] && named=()
      "$bin/hmi" plan --plaintext --planner "$address" "${named[@]}" --scenario pick-place \
        --quiet >/dev/null
    done
    planned=$(awk '/^VmRSS/ {print $2}' "/proc/$pid/status")
    hwm=$(awk '/^VmHWM/ {print $2}' "/proc/$pid/status")
  fi
  kill -TERM "$pid"
  wait "$pid" || true
  echo "$(echo "$t1 - $t0" | bc -l) $rss $hwm $cpu $planned"
}

printf '%-10s %10s %10s %10s %12s %10s\n' case start_s cpu_s rss_MiB planned_MiB peak_MiB
for c in "${cases[@]}"; do
  : >"$tmp/runs"
  for ((i = 0; i < runs; i++)); do start_once "$c" >>"$tmp/runs"; done
  s=$(awk '{print $1}' "$tmp/runs" | median)
  r=$(awk '{print $2}' "$tmp/runs" | median)
  h=$(awk '{print $3}' "$tmp/runs" | median)
  u=$(awk '{print $4}' "$tmp/runs" | median)
  p=$(awk '{print $5}' "$tmp/runs" | median)
  [[ "$p" == nan ]] && p=- || p=$(printf '%.1f' "$(echo "$p / 1024" | bc -l)")
  printf '%-10s %10.3f %10.2f %10.1f %12s %10.1f\n' "$c" "$s" "$u" "$(echo "$r / 1024" | bc -l)" \
    "$p" "$(echo "$h / 1024" | bc -l)"
done
