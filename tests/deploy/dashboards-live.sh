#!/usr/bin/env bash
# Runs every Grafana dashboard query and the recording rules against a real Prometheus (Debian's)
# that scrapes the real services on loopback: two collisiond pods, a planner checking on them
# (batch), a machine box on the virtual bus. It plans once through the stack (hmi plan --planner)
# twice and executes a short PTP move on the box (hmi execute), waits for scrapes and rule evaluation,
# then asks Prometheus's HTTP API for each panel query and prints how many series it returns.
# Fails when a query is refused, or when a panel that this traffic must feed comes back empty.
# Not part of the default test run (about 30-60 s). Usage: tests/deploy/dashboards-live.sh BUILD_DIR [BIN_DIR]
set -uo pipefail
BUILD="${1:?usage: dashboards-live.sh BUILD_DIR}"
BIN="${2:-$BUILD/bin}"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
. "$ROOT/tests/deploy/processes.sh"   # TMP, pids, cleanup on exit

# start NAME LOG ARGS...: waits for "NAME listening on" and "NAME metrics on"; sets PORT, MPORT.
start() {
  local name="$1" log="$2"
  shift 2
  "$BIN/$name" "$@" >"$TMP/$log.out" 2>"$TMP/$log.err" &
  local pid=$!
  pids+=("$pid")
  for _ in $(seq 1 300); do
    PORT=$(sed -n "s/^$name listening on .*:\([0-9]*\)$/\1/p" "$TMP/$log.out")
    MPORT=$(sed -n "s/^$name metrics on .*:\([0-9]*\)$/\1/p" "$TMP/$log.out")
    if [ -n "$PORT" ] && [ -n "$MPORT" ]; then return 0; fi
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.1
  done
  echo "FAIL $name did not start: $(tail -3 "$TMP/$log.err")"
  exit 1
}
L=(--plaintext --listen=127.0.0.1:0 --metrics-listen=127.0.0.1:0)
start collisiond pod1 "${L[@]}" --threads=1
c1=$PORT m1=$MPORT
start collisiond pod2 "${L[@]}" --threads=1
c2=$PORT m2=$MPORT
start machinebox box "${L[@]}" --can=virtual
b=$PORT mb=$MPORT
start planner planner "${L[@]}" --scenario=pick-place --collision=batch \
  "--collision-target=ipv4:127.0.0.1:$c1,127.0.0.1:$c2"
p=$PORT mp=$MPORT

# A free port for Prometheus.
pport=$(cd "$ROOT/tools/deploy-validate" && node -e 'const s=require("net").createServer().listen(0,"127.0.0.1",()=>{console.log(s.address().port);s.close();})')
cp -r "$ROOT/deploy/prometheus/rules" "$TMP/rules"
cat >"$TMP/prometheus.yml" <<EOF
global: {scrape_interval: 1s, evaluation_interval: 1s}
rule_files: [rules/*.yml]
scrape_configs:
  - {job_name: collisiond, static_configs: [{targets: ["127.0.0.1:$m1", "127.0.0.1:$m2"]}]}
  - {job_name: planner, static_configs: [{targets: ["127.0.0.1:$mp"]}]}
  - {job_name: machinebox, static_configs: [{targets: ["127.0.0.1:$mb"]}]}
EOF
sed -i 's/interval: 15s/interval: 1s/' "$TMP"/rules/*.yml
prometheus --config.file="$TMP/prometheus.yml" --storage.tsdb.path="$TMP/data" \
  --web.listen-address="127.0.0.1:$pport" >"$TMP/prometheus.log" 2>&1 &
pids+=($!)
api="http://127.0.0.1:$pport/api/v1"
for _ in $(seq 1 100); do curl -sf "$api/status/buildinfo" >/dev/null && break; sleep 0.2; done

# Traffic: a short move on the box (first, while the simulated arm is where the move starts), then
# two plans through the pods (a labelled series is born with its first observation, so rate()
# sees only the second).
"$BIN/hmi" plan --local --scenario pick-place --type ptp --start-joints 0,0,0,0,0,0 \
  --goal-joints 0,-0.3,0.6,0,0.4,0 --out "$TMP/ptp.json" >/dev/null 2>&1 \
  && "$BIN/hmi" execute --machinebox "127.0.0.1:$b" --quiet "$TMP/ptp.json" >"$TMP/exec.out" 2>&1 \
  || echo "note hmi execute: $(tail -2 "$TMP/exec.out" 2>/dev/null)"
for seed in 4 4; do
  "$BIN/hmi" plan --planner "127.0.0.1:$p" --scenario pick-place --type rrt --seed "$seed" >"$TMP/plan.out" 2>&1 \
    || { echo "FAIL hmi plan: $(tail -3 "$TMP/plan.out")"; exit 1; }
  sleep 1.5
done
sleep 4   # scrapes (1 s) and two rule evaluations after the traffic

# Panels that this traffic must feed (the rest may be empty: no errors, no stream setpoints ...).
must='collisiond pods up|CD queries / s \(total\)|CD queries / s per pod|Check latency quantiles|Batch sizes|Planning duration by robot and result|Plans by robot and result|Planner -> pod call latency by robot|Cycle jitter and period|CAN frames / s|Pods up by service'
(cd "$ROOT/tools/deploy-validate" && node --input-type=module -e '
  import { readFileSync } from "node:fs";
  const [dash, api, must] = process.argv.slice(1);
  const d = JSON.parse(readFileSync(dash, "utf8"));
  const mustRe = new RegExp(`^(${must})$`);
  let bad = 0, fed = 0, total = 0;
  for (const p of d.panels.filter((x) => x.type !== "row")) {
    const counts = [];
    for (const t of p.targets) {
      const expr = t.expr.replaceAll("$__rate_interval", "1m");
      const r = await fetch(`${api}/query?query=${encodeURIComponent(expr)}`);
      const j = await r.json();
      if (j.status !== "success") { console.log(`FAIL ${p.title} ${t.refId}: ${j.error}`); bad++; continue; }
      counts.push(j.data.result.filter((s) => !Number.isNaN(Number(s.value[1]))).length);
    }
    total++;
    const n = counts.reduce((a, b) => a + b, 0);
    if (n > 0) fed++;
    const need = mustRe.test(p.title);
    if (need && n === 0) bad++;
    console.log(`${need && n === 0 ? "FAIL" : "ok  "} ${p.title}: series per query ${counts.join(",")}`);
  }
  for (const rec of ["instance:vrc_collisiond_configurations:rate1m", "job_method:vrc_collisiond_query_latency_seconds:p99", "job_type_result:vrc_planner_planning_duration_seconds:p50"]) {
    const j = await (await fetch(`${api}/query?query=${rec}`)).json();
    const n = (j.data?.result || []).filter((x) => !Number.isNaN(Number(x.value[1]))).length;
    if (n === 0) bad++;
    console.log(`${n ? "ok  " : "FAIL"} recording rule ${rec}: ${n} series`);
  }
  for (const m of ["vrc_machinebox_missed_cycles_total", "vrc_machinebox_faults_total", "vrc_machinebox_watchdog_trips_total"]) {
    const j = await (await fetch(`${api}/query?query=${m}`)).json();
    console.log(`note ${m} = ${j.data?.result?.[0]?.value?.[1] ?? "none"}`);
  }
  console.log(`dashboards-live: ${fed}/${total} panels with data, ${bad} failures`);
  process.exit(bad ? 1 : 0);
' "$ROOT/deploy/grafana/dashboards/vrc-overview.json" "$api" "$must")
