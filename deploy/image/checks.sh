# Check counters and step banners shared by the deployment scripts (smoke.sh,
# ../compose/run-live.sh, tests/deploy/validate.sh):
# source it, call pass/fail per check and step per phase, and exit non-zero when $failed > 0.
failed=0
checks=0
t0=$SECONDS
pass() { checks=$((checks + 1)); echo "ok   $*"; }
fail() { checks=$((checks + 1)); failed=$((failed + 1)); echo "FAIL $*"; }
step() { echo "== [$((SECONDS - t0))s] $*"; }
