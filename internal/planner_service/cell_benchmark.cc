// Cost of the shared cell's cross-check (Cell::Begin): the bundled Pick & Place arm twice at the
// base poses of data/cells/shared-table.yaml (0.9 m apart, facing each other), both leaning away
// from each other (joint_2 from 0 to -1.2 rad) so that no sample touches and every sample is
// checked: arm_right's trajectory against arm_left's running one, for trajectories of 2 s at
// 4 ms and at 25 ms cycles (501 and 81 samples). build/bin/cell_benchmark.
#include <benchmark/benchmark.h>

#include <memory>

#include "internal/common/check.h"
#include "internal/common/clock.h"
#include "internal/geometry/geometry.h"
#include "internal/planner_service/cell.h"
#include "internal/testing/test_robots.h"

namespace vrc::planner {
namespace {

interpolation::Trajectory Lean(int num_positions, double duration_s, double cycle_s) {
  interpolation::Trajectory trajectory;
  const int n = static_cast<int>(duration_s / cycle_s + 0.5);
  for (int i = 0; i <= n; ++i) {
    interpolation::TrajectoryPoint p;
    p.time_from_start_s = i * cycle_s;
    p.positions = Eigen::VectorXd::Zero(num_positions);
    p.positions[1] = -1.2 * i / n;
    trajectory.points.push_back(p);
  }
  return trajectory;
}

void BM_CrossCheck(benchmark::State& state) {
  const double cycle_s = state.range(0) * 1e-3;
  const scene::Scenario scenario = vrc::testing::PickPlaceScenario();
  const std::shared_ptr<const model::RobotModel> robot = vrc::testing::PickPlaceRobot(scenario);
  const CellMember left{"arm_left", robot, Eigen::Isometry3d::Identity()};
  const CellMember right{
      "arm_right", robot,
      geometry::PoseFromXyzRpy(Eigen::Vector3d(0.9, 0, 0), Eigen::Vector3d(0, 0, M_PI))};
  const interpolation::Trajectory trajectory = Lean(robot->num_positions(), 2.0, cycle_s);
  FakeClock clock;
  Cell cell("table", 0.0, &clock);
  VRC_CHECK(cell.Begin(left, trajectory).ok());
  for (auto _ : state) {
    const absl::Status admitted = cell.Begin(right, trajectory);
    VRC_CHECK(admitted.ok()) << admitted;
    benchmark::DoNotOptimize(admitted);
  }
  state.counters["samples"] = static_cast<double>(trajectory.points.size());
  state.counters["per_sample"] = benchmark::Counter(
      static_cast<double>(trajectory.points.size()),
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_CrossCheck)->Arg(4)->Arg(25)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace vrc::planner

BENCHMARK_MAIN();
