#include "internal/planner_service/planner_metrics.h"

#include <string>

#include "internal/metrics/metrics.h"

namespace vrc::planner {
namespace {

prometheus::Histogram::BucketBoundaries ExponentialBuckets(double start, double factor, int count) {
  prometheus::Histogram::BucketBoundaries b;
  double v = start;
  for (int i = 0; i < count; ++i, v *= factor) b.push_back(v);
  return b;
}

}  // namespace

PlannerMetrics::PlannerMetrics(prometheus::Registry& registry)
    : plans_(prometheus::BuildCounter()
                 .Name("vrc_planner_plans_total")
                 .Help("Plan and PlanStream requests by planning type and result")
                 .Register(registry)),
      duration_(prometheus::BuildHistogram()
                    .Name("vrc_planner_planning_duration_seconds")
                    .Help("Wall-clock time of a plan request by planning type and result")
                    .Register(registry)),
      tree_size_(prometheus::BuildHistogram()
                     .Name("vrc_planner_tree_size_nodes")
                     .Help("RRT tree size of solved plans")
                     .Register(registry)),
      cd_queries_(prometheus::BuildCounter()
                      .Name("vrc_planner_cd_queries_total")
                      .Help("Collision-detection queries (configurations) of solved plans")
                      .Register(registry)),
      remote_calls_(prometheus::BuildCounter()
                        .Name("vrc_planner_remote_calls_total")
                        .Help("RPCs to collision pods made by solved plans")
                        .Register(registry)),
      remote_latency_(prometheus::BuildHistogram()
                          .Name("vrc_planner_remote_call_duration_seconds")
                          .Help("Latency of one RPC to a collision pod, by method")
                          .Register(registry)),
      in_flight_(prometheus::BuildGauge()
                     .Name("vrc_planner_plans_in_flight")
                     .Help("Plan requests being worked on")
                     .Register(registry)),
      scene_builds_(prometheus::BuildCounter()
                        .Name("vrc_planner_scene_checkers_built_total")
                        .Help("In-process collision checkers built for a new scene")
                        .Register(registry)),
      shed_(prometheus::BuildCounter()
                .Name("vrc_planner_plans_shed_total")
                .Help("Plan requests refused at once (RESOURCE_EXHAUSTED): "
                      "--max-concurrent-plans were in progress")
                .Register(registry)) {}

void PlannerMetrics::RecordPlan(absl::string_view robot, absl::string_view type,
                                absl::string_view result, double seconds) {
  const prometheus::Labels labels{
      {"robot", std::string(robot)}, {"type", std::string(type)}, {"result", std::string(result)}};
  plans_.Add(labels).Increment();
  duration_.Add(labels, ExponentialBuckets(0.001, 2, 20)).Observe(seconds);
}

void PlannerMetrics::RecordSolved(absl::string_view robot, absl::string_view type,
                                  const planning::PlanStats& stats) {
  const std::string robot_label(robot);
  if (type == "rrt" || type == "connect") {
    tree_size_.Add({{"robot", robot_label}}, ExponentialBuckets(1, 2, 21)).Observe(stats.tree_size);
  }
  cd_queries_.Add({{"robot", robot_label}, {"type", std::string(type)}})
      .Increment(static_cast<double>(stats.cd_queries));
  remote_calls_.Add({{"robot", robot_label}}).Increment(static_cast<double>(stats.remote_calls));
}

void PlannerMetrics::ObserveRemoteCall(absl::string_view robot, absl::string_view method,
                                       double seconds) {
  remote_latency_
      .Add({{"robot", std::string(robot)}, {"method", std::string(method)}},
           metrics::LatencyBucketsSeconds())
      .Observe(seconds);
}

void PlannerMetrics::RecordShed(absl::string_view robot) {
  shed_.Add({{"robot", std::string(robot)}}).Increment();
}

void PlannerMetrics::RecordSceneCheckerBuilt(absl::string_view robot) {
  scene_builds_.Add({{"robot", std::string(robot)}}).Increment();
}

prometheus::Gauge& PlannerMetrics::in_flight(absl::string_view robot) {
  return in_flight_.Add({{"robot", std::string(robot)}});
}

}  // namespace vrc::planner
