// The planner's Prometheus metrics (names vrc_planner_<what>_<unit>):
//   vrc_planner_plans_total{type,result}                 counter; result "ok" or the status code
//                                                        in lower case ("deadline_exceeded")
//   vrc_planner_planning_duration_seconds{type,result}   histogram, wall clock of the request
//   vrc_planner_tree_size_nodes                          histogram of solved RRT plans
//   vrc_planner_cd_queries_total{type}                   counter, configurations checked
//   vrc_planner_remote_calls_total                       counter, RPCs to collision pods
//   vrc_planner_remote_call_duration_seconds{method}     histogram, fed through ObserveRemoteCall
//   vrc_planner_plans_in_flight                          gauge
//   vrc_planner_scene_checkers_built_total               counter, checker (BVH) builds per scene
//
// Thread-safe.
#pragma once

#include "absl/strings/string_view.h"
#include "internal/planning/planner.h"
#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"

namespace vrc::planner {

class PlannerMetrics {
 public:
  // Registers the families in `registry`, which must outlive this object.
  explicit PlannerMetrics(prometheus::Registry& registry);

  // One request ended: `result` "ok" or a lower-case status code name.
  void RecordPlan(absl::string_view type, absl::string_view result, double seconds);
  void RecordSolved(absl::string_view type, const planning::PlanStats& stats);
  // The hook for remote checkers: one RPC to a pod took `seconds` (method "CheckStream",
  // "CheckAngles", ...).
  void ObserveRemoteCall(absl::string_view method, double seconds);
  void RecordSceneCheckerBuilt() { scene_builds_.Increment(); }
  prometheus::Gauge& in_flight() { return in_flight_; }

 private:
  prometheus::Family<prometheus::Counter>& plans_;
  prometheus::Family<prometheus::Histogram>& duration_;
  prometheus::Histogram& tree_size_;
  prometheus::Family<prometheus::Counter>& cd_queries_;
  prometheus::Counter& remote_calls_;
  prometheus::Family<prometheus::Histogram>& remote_latency_;
  prometheus::Gauge& in_flight_;
  prometheus::Counter& scene_builds_;
};

}  // namespace vrc::planner
