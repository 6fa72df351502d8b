# Sourced by the live test scripts (smoke-args.sh, dashboards-live.sh): a scratch directory $TMP,
# and every pid appended to $pids is killed and reaped, and $TMP removed, when the script exits.
TMP="$(mktemp -d)"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null; done
  rm -rf "$TMP"
}
trap cleanup EXIT
