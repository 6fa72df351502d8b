// Writes dashboards/vrc-overview.json (run: node deploy/grafana/generate-dashboard.mjs).
// tests/deploy/validate.sh checks that the JSON is what this script makes, that every query
// parses (promtool) and that every metric it names is one the services export.
import { writeFileSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const ds = { type: "prometheus", uid: "${datasource}" };
let nextId = 1;
const row = (title, y) => ({ type: "row", id: nextId++, title, collapsed: false, gridPos: { h: 1, w: 24, x: 0, y }, panels: [] });
function panel(type, title, description, targets, unit, gridPos, extra = {}) {
  return {
    type, id: nextId++, title, description, datasource: ds, gridPos,
    targets: targets.map(([expr, legendFormat], i) => ({ refId: String.fromCharCode(65 + i), datasource: ds, expr, legendFormat })),
    fieldConfig: { defaults: { unit }, overrides: [] },
    options: type === "stat" ? { reduceOptions: { calcs: ["lastNotNull"] }, colorMode: "value" } : { legend: { displayMode: "table", placement: "right", calcs: ["lastNotNull", "max"] }, tooltip: { mode: "multi" } },
    ...extra,
  };
}
const q = (phi, metric, by) => `histogram_quantile(${phi}, sum by (${by}le) (rate(${metric}_bucket[$__rate_interval])))`;
const P = [];
P.push(row("Collision pods", 0));
P.push(panel("stat", "collisiond pods up", "Pods answering scrapes (job collisiond).", [['count(up{job="collisiond"} == 1)', "pods"]], "short", { h: 4, w: 4, x: 0, y: 1 }));
P.push(panel("stat", "CD queries / s (total)", "Configurations checked per second over all pods.", [["sum(rate(vrc_collisiond_configurations_total[$__rate_interval]))", "total"]], "short", { h: 4, w: 4, x: 0, y: 5 }));
P.push(panel("timeseries", "CD queries / s per pod", "Configurations checked per second by each pod, and the total: an even split means round_robin reaches every pod.", [["sum by (instance) (rate(vrc_collisiond_configurations_total[$__rate_interval]))", "{{instance}}"], ["sum(rate(vrc_collisiond_configurations_total[$__rate_interval]))", "total"]], "short", { h: 8, w: 10, x: 4, y: 1 }));
P.push(panel("timeseries", "Check latency quantiles", "Handler time per call (CheckStream: per message) from the pods' histograms, by method: p50, p90, p99.", [[q(0.5, "vrc_collisiond_query_latency_seconds", "method, "), "p50 {{method}}"], [q(0.9, "vrc_collisiond_query_latency_seconds", "method, "), "p90 {{method}}"], [q(0.99, "vrc_collisiond_query_latency_seconds", "method, "), "p99 {{method}}"]], "s", { h: 8, w: 10, x: 14, y: 1 }));
P.push(panel("timeseries", "Batch sizes", "Configurations per CheckBatch (unary and in CheckStream): p50, p99 and the mean.", [[q(0.5, "vrc_collisiond_batch_size_configurations", ""), "p50"], [q(0.99, "vrc_collisiond_batch_size_configurations", ""), "p99"], ["sum(rate(vrc_collisiond_batch_size_configurations_sum[$__rate_interval])) / sum(rate(vrc_collisiond_batch_size_configurations_count[$__rate_interval]))", "mean"]], "short", { h: 8, w: 8, x: 0, y: 9 }));
P.push(panel("timeseries", "Calls, errors, in flight", "Calls (stream messages) per second by method, errors by method and code, and calls being handled.", [["sum by (method) (rate(vrc_collisiond_queries_total[$__rate_interval]))", "{{method}}"], ["sum by (method, code) (rate(vrc_collisiond_errors_total[$__rate_interval]))", "error {{method}} {{code}}"], ["sum(vrc_collisiond_in_flight_requests)", "in flight"]], "short", { h: 8, w: 8, x: 8, y: 9 }));
P.push(panel("timeseries", "Scene cache", "Scene cache hits and misses per second, scenes built (each costs a pod ~0.4 s) and cached.", [["sum(rate(vrc_collisiond_scene_cache_hits_total[$__rate_interval]))", "hits"], ["sum(rate(vrc_collisiond_scene_cache_misses_total[$__rate_interval]))", "misses"], ["sum(rate(vrc_collisiond_scene_builds_total[$__rate_interval]))", "builds"], ["max(vrc_collisiond_scenes_cached)", "cached (max pod)"]], "short", { h: 8, w: 8, x: 16, y: 9 }));
P.push(row("Planner", 17));
// One planner serves several robots (planner --robots): every planner panel is split by robot.
P.push(panel("timeseries", "Planning duration by robot and result", "Wall-clock time of plan requests (p50, p99) per robot of the planner (label robot: the name in its --robots list), planning type and result (ok or the status code), over all planner replicas.", [[q(0.5, "vrc_planner_planning_duration_seconds", "robot, type, result, "), "p50 {{robot}} {{type}} {{result}}"], [q(0.99, "vrc_planner_planning_duration_seconds", "robot, type, result, "), "p99 {{robot}} {{type}} {{result}}"]], "s", { h: 8, w: 12, x: 0, y: 18 }));
P.push(panel("timeseries", "Plans by robot and result", "Plan requests per second by robot, type and result; and plans in flight per robot.", [["sum by (robot, type, result) (rate(vrc_planner_plans_total[$__rate_interval]))", "{{robot}} {{type}} {{result}}"], ["sum by (robot) (vrc_planner_plans_in_flight)", "in flight {{robot}}"]], "reqps", { h: 8, w: 6, x: 12, y: 18 }));
P.push(panel("timeseries", "Planner -> pod call latency by robot", "Latency of one RPC from the planner to a collision pod (p50, p99) by robot and method: every robot's checks go to the same pool of pods.", [[q(0.5, "vrc_planner_remote_call_duration_seconds", "robot, method, "), "p50 {{robot}} {{method}}"], [q(0.99, "vrc_planner_remote_call_duration_seconds", "robot, method, "), "p99 {{robot}} {{method}}"]], "s", { h: 8, w: 6, x: 18, y: 18 }));
P.push(row("Machine box", 26));
P.push(panel("timeseries", "Setpoint latency", "Stream setpoints: transport (client send time to arrival at the controller) and queueing (arrival to its CAN frames sent), p50 and p99.", [[q(0.5, "vrc_machinebox_setpoint_transport_latency_seconds", ""), "transport p50"], [q(0.99, "vrc_machinebox_setpoint_transport_latency_seconds", ""), "transport p99"], [q(0.5, "vrc_machinebox_setpoint_queueing_latency_seconds", ""), "queueing p50"], [q(0.99, "vrc_machinebox_setpoint_queueing_latency_seconds", ""), "queueing p99"]], "s", { h: 8, w: 8, x: 0, y: 27 }));
P.push(panel("timeseries", "Cycle jitter and period", "Cycle wake-up minus its slot time (jitter, p50/p99) and start-to-start period p99 (25 ms by default).", [[q(0.5, "vrc_machinebox_cycle_jitter_seconds", ""), "jitter p50"], [q(0.99, "vrc_machinebox_cycle_jitter_seconds", ""), "jitter p99"], [q(0.99, "vrc_machinebox_cycle_period_seconds", ""), "period p99"]], "s", { h: 8, w: 8, x: 8, y: 27 }));
P.push(panel("timeseries", "Watchdog trips, faults, missed cycles", "Counts over 5 minutes: stream watchdog trips (arm halted until Reset), FAULT entries, cycle slots skipped, CAN send errors.", [["sum(increase(vrc_machinebox_watchdog_trips_total[5m]))", "watchdog trips"], ["sum(increase(vrc_machinebox_faults_total[5m]))", "faults"], ["sum(increase(vrc_machinebox_missed_cycles_total[5m]))", "missed cycles"], ["sum(increase(vrc_machinebox_can_send_errors_total[5m]))", "CAN send errors"]], "short", { h: 8, w: 8, x: 16, y: 27 }));
P.push(panel("timeseries", "CAN frames / s", "Frames the box sends per second (setpoints, STARTMOVE, watchdog, state queries).", [["sum(rate(vrc_machinebox_can_frames_sent_total[$__rate_interval]))", "frames/s"]], "short", { h: 6, w: 12, x: 0, y: 35 }));
P.push(panel("timeseries", "Pods up by service", "Replicas answering scrapes per job.", [['count by (job) (up{job=~"collisiond|planner|machinebox"} == 1)', "{{job}}"]], "short", { h: 6, w: 12, x: 12, y: 35 }));

const dashboard = {
  uid: "vrc-overview", title: "vrc overview", tags: ["vrc"], timezone: "browser", schemaVersion: 39, version: 1,
  editable: false, refresh: "10s", time: { from: "now-30m", to: "now" },
  templating: { list: [{ name: "datasource", type: "datasource", query: "prometheus", current: { text: "Prometheus", value: "prometheus" }, hide: 0 }] },
  annotations: { list: [] },
  panels: P,
};
const out = join(dirname(fileURLToPath(import.meta.url)), "dashboards", "vrc-overview.json");
writeFileSync(out, JSON.stringify(dashboard, null, 2) + "\n");
console.log(`wrote ${out} (${P.length} panels)`);
