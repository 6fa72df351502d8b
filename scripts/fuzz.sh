#!/usr/bin/env bash
# Fuzzes every target of tests/fuzz for a bounded time, one after the other, under nice:
#   scripts/fuzz.sh [SECONDS_PER_TARGET]     (default 60; FUZZ_TARGETS="urdf scene" picks some)
# Configures a clang build with -DVRC_FUZZ=ON in build-fuzz/ (libFuzzer, ASan, UBSan), builds
# the targets, and runs each from its seed corpus (tests/fuzz/corpus/<target>, read only) with
# a working corpus in build-fuzz/fuzz-work/<target>/ that keeps what it finds between runs.
# Inputs that crash, hang (-timeout=10 s), leak or exceed 2 GB are written there as crash-*,
# timeout-*, leak-*, oom-* and listed at the end; the exit status is 1 when there is any. To
# keep one as a regression case, fix the bug and copy the file into tests/fuzz/corpus/<target>/
# (the normal build replays it: ctest -L fuzz_replay). CI runs only that replay; this script is
# for longer runs. Does not install anything (scripts/install-deps.sh does).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
case "$seconds" in
  '' | *[!0-9]*) echo "fuzz.sh: SECONDS_PER_TARGET must be a positive integer, not '$seconds'" >&2; exit 2 ;;
esac
build_dir=build-fuzz
launcher=()
if command -v ccache >/dev/null 2>&1; then
  launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
fi
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVRC_FUZZ=ON \
  -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ "${launcher[@]}" >/dev/null

targets=()
if [ -n "${FUZZ_TARGETS:-}" ]; then
  read -r -a targets <<<"$FUZZ_TARGETS"
else
  for dir in tests/fuzz/corpus/*/; do targets+=("$(basename "$dir")"); done
fi
nice ninja -C "$build_dir" -j"$(nproc)" "${targets[@]/#/fuzz_}"

found=()
printf '%-20s %8s %10s %8s %s\n' target seconds execs corpus new-artifacts >"$build_dir/fuzz-summary.txt"
for t in "${targets[@]}"; do
  work="$build_dir/fuzz-work/$t"
  mkdir -p "$work"
  before=$(ls "$work" | grep -cE '^(crash|timeout|leak|oom)-' || true)
  log="$work.log"
  echo "fuzz.sh: $t for ${seconds} s (log $log)"
  start=$(date +%s)
  # libFuzzer exits non-zero on a finding; the loop goes on to the next target.
  nice "$build_dir/fuzz/fuzz_$t" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$work/" "$work" "tests/fuzz/corpus/$t" >"$log" 2>&1 || true
  elapsed=$(($(date +%s) - start))
  execs=$(grep -oE 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -oE '[0-9]+$' || echo "?")
  corpus=$(find "$work" -maxdepth 1 -type f ! -name '*-*' | wc -l)
  after=$(ls "$work" | grep -cE '^(crash|timeout|leak|oom)-' || true)
  new=$((after - before))
  printf '%-20s %8s %10s %8s %s\n' "$t" "$elapsed" "$execs" "$corpus" "$new" >>"$build_dir/fuzz-summary.txt"
  if [ "$new" -gt 0 ]; then
    while read -r f; do found+=("$work/$f"); done < <(ls -t "$work" | grep -E '^(crash|timeout|leak|oom)-' | head -n "$new")
  fi
done
cat "$build_dir/fuzz-summary.txt"
if [ ${#found[@]} -gt 0 ]; then
  echo "fuzz.sh: new inputs to look at (reproduce: $build_dir/fuzz/fuzz_TARGET FILE):"
  printf '  %s\n' "${found[@]}"
  exit 1
fi
echo "fuzz.sh: no crash, hang, leak or out-of-memory in ${#targets[@]} targets"
