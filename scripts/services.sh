# Sourced by the demo scripts: background services stopped on exit. Set $out (the log directory,
# default out) and $demo_name (messages, default demo) before sourcing.
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
}
trap cleanup EXIT

# start NAME ARGS...: runs a server in the background (stdout OUT/NAME.out, stderr OUT/NAME.log)
# and sets $address to the HOST:PORT it printed ("NAME listening on HOST:PORT").
start() {
  local name=$1 dir=${out:-out}
  shift
  "$@" >"$dir/$name.out" 2>"$dir/$name.log" &
  pids+=($!)
  for _ in $(seq 1 300); do
    address=$(sed -n 's/.* listening on //p' "$dir/$name.out" | head -n1)
    if [ -n "$address" ]; then return 0; fi
    if ! kill -0 "${pids[-1]}" 2>/dev/null; then break; fi
    sleep 0.1
  done
  echo "${demo_name:-demo}: $name did not start; its log:" >&2
  cat "$dir/$name.log" >&2
  exit 1
}
