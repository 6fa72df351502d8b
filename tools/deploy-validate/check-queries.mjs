// Checks the PromQL of vrc's dashboards and rules against the metrics the services really export.
// Usage: node check-queries.mjs METRICS.txt OUT-RULES.yml FILE...
//   METRICS.txt: the metric names registered in the code, one a line (validate.sh greps them).
//   FILE: Grafana dashboard JSON, Prometheus rule files, prometheus-adapter rules (YAML).
// Every vrc_* name a query uses (less _bucket/_sum/_count) must be in METRICS.txt, or be a
// recording rule defined in the rule files. Every dashboard query is written to OUT-RULES.yml as
// a recording rule ($__rate_interval -> 1m) so that `promtool check rules` parses it.
// Dashboards are also checked for unique panel ids, a datasource on every target and gridPos.
import { readFileSync, writeFileSync } from "node:fs";
import { parse } from "yaml";

const [metricsFile, outRules, ...files] = process.argv.slice(2);
if (!metricsFile || !outRules || files.length === 0) {
  console.error("usage: node check-queries.mjs METRICS.txt OUT-RULES.yml FILE...");
  process.exit(2);
}
const exported = new Set(readFileSync(metricsFile, "utf8").split("\n").filter(Boolean));
const errors = [];
const queries = []; // {where, expr, dashboard}
const recorded = new Set();

for (const f of files) {
  const text = readFileSync(f, "utf8");
  if (f.endsWith(".json")) {
    let d;
    try {
      d = JSON.parse(text);
    } catch (e) {
      errors.push(`${f}: not JSON: ${e.message}`);
      continue;
    }
    if (!d.uid || !d.title || !Array.isArray(d.panels)) errors.push(`${f}: needs uid, title, panels`);
    const ids = new Set();
    for (const p of d.panels || []) {
      if (ids.has(p.id)) errors.push(`${f}: panel id ${p.id} repeated`);
      ids.add(p.id);
      if (!p.gridPos) errors.push(`${f}: panel '${p.title}' has no gridPos`);
      if (p.type === "row") continue;
      if (!p.targets?.length) errors.push(`${f}: panel '${p.title}' has no query`);
      for (const t of p.targets || []) {
        if (!t.datasource?.uid) errors.push(`${f}: panel '${p.title}' ${t.refId}: no datasource`);
        if (!t.expr) errors.push(`${f}: panel '${p.title}' ${t.refId}: empty expr`);
        else queries.push({ where: `${f}: panel '${p.title}' ${t.refId}`, expr: t.expr, dashboard: true });
      }
    }
  } else {
    const y = parse(text);
    for (const g of y?.groups || []) {
      for (const r of g.rules || []) {
        if (r.record) recorded.add(r.record);
        queries.push({ where: `${f}: ${r.record || r.alert}`, expr: String(r.expr) });
      }
    }
    for (const r of y?.rules || []) {
      // prometheus-adapter: the series it discovers.
      queries.push({ where: `${f}: adapter rule`, expr: String(r.seriesQuery) });
    }
  }
}

let names = 0;
for (const q of queries) {
  for (const m of q.expr.matchAll(/(?<![:\w])vrc_[a-z0-9_]+/g)) {
    const full = m[0];
    const base = full.replace(/_(bucket|sum|count)$/, "");
    names++;
    if (!exported.has(full) && !exported.has(base) && !recorded.has(full)) {
      errors.push(`${q.where}: metric ${full} is not exported by any service`);
    }
  }
  // Recording-rule names (level:metric:ops) used in queries must be defined.
  for (const m of q.expr.matchAll(/\b[a-z_]+:vrc_[a-z0-9_]+:[a-z0-9_]+/g)) {
    if (!recorded.has(m[0])) errors.push(`${q.where}: recording rule ${m[0]} is not defined`);
  }
}

const dash = queries.filter((q) => q.dashboard);
const lines = ["groups:", "  - name: dashboard-queries", "    rules:"];
dash.forEach((q, i) => {
  const expr = q.expr.replaceAll("$__rate_interval", "1m").replaceAll("$__range", "1h").replaceAll("$__interval", "15s");
  lines.push(`      - record: dashboard:query_${i}`, `        expr: ${JSON.stringify(expr)}`);
});
writeFileSync(outRules, lines.join("\n") + "\n");

for (const e of errors) console.log(`FAIL ${e}`);
console.log(`check-queries: ${queries.length} queries (${dash.length} in dashboards), ${names} metric references, ${errors.length} errors`);
process.exit(errors.length ? 1 : 0);
