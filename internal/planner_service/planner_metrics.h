// The planner's Prometheus metrics (names vrc_planner_<what>_<unit>), each labelled with the
// robot the plan is for (robot="arm_left": the planner's name for it, its model's name when the
// planner serves one robot):
//   vrc_planner_plans_total{robot,type,result}           counter; result "ok" or the status code
//                                                        in lower case ("deadline_exceeded")
//   vrc_planner_planning_duration_seconds{robot,type,result}  histogram, wall clock of the request
//   vrc_planner_tree_size_nodes{robot}                   histogram of solved RRT plans
//   vrc_planner_cd_queries_total{robot,type}             counter, configurations checked
//   vrc_planner_remote_calls_total{robot}                counter, RPCs to collision pods
//   vrc_planner_remote_call_duration_seconds{robot,method}  histogram, fed through
//                                                        ObserveRemoteCall
//   vrc_planner_plans_in_flight{robot}                   gauge
//   vrc_planner_scene_checkers_built_total{robot}        counter, checker (BVH) builds per scene
//   vrc_planner_plans_shed_total{robot}                  counter, requests refused at once under
//                                                        overload (--max-concurrent-plans)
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

  // One request for `robot` ended: `result` "ok" or a lower-case status code name.
  void RecordPlan(absl::string_view robot, absl::string_view type, absl::string_view result,
                  double seconds);
  void RecordSolved(absl::string_view robot, absl::string_view type,
                    const planning::PlanStats& stats);
  // The hook for remote checkers: one RPC to a pod for `robot` took `seconds` (method
  // "CheckStream", "CheckAngles", ...).
  void ObserveRemoteCall(absl::string_view robot, absl::string_view method, double seconds);
  void RecordSceneCheckerBuilt(absl::string_view robot);
  void RecordShed(absl::string_view robot);
  prometheus::Gauge& in_flight(absl::string_view robot);

 private:
  prometheus::Family<prometheus::Counter>& plans_;
  prometheus::Family<prometheus::Histogram>& duration_;
  prometheus::Family<prometheus::Histogram>& tree_size_;
  prometheus::Family<prometheus::Counter>& cd_queries_;
  prometheus::Family<prometheus::Counter>& remote_calls_;
  prometheus::Family<prometheus::Histogram>& remote_latency_;
  prometheus::Family<prometheus::Gauge>& in_flight_;
  prometheus::Family<prometheus::Counter>& scene_builds_;
  prometheus::Family<prometheus::Counter>& shed_;
};

}  // namespace vrc::planner
