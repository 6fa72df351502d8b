// Cost of one whole-robot query (IsConfigurationFree) of the FCL checker with and without the
// sphere prefilter (link_spheres.h): the bundled Pick & Place robot in its cell, and the Panda in
// MotionBenchMaker's box scene 1 (../shared, skipped when absent). Each benchmark cycles through
// 2048 configurations drawn uniformly in the limits that are free (or in collision), so history
// (the last contact, remembered self pairs) helps as little as in a planner's random samples.
// Also the time to build the spheres of each robot. build/bin/fcl_checker_benchmark.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "internal/collision/fcl_checker.h"
#include "internal/collision/link_spheres.h"
#include "internal/common/check.h"
#include "internal/common/rng.h"
#include "internal/scene/moveit_scene.h"
#include "internal/testing/test_robots.h"

namespace vrc::collision {
namespace {

struct Problem {
  std::unique_ptr<model::RobotModel> robot;
  scene::Scene scene;
  std::optional<AllowedCollisionMatrix> acm;
  std::vector<Eigen::VectorXd> free, colliding;
};

void Sample(Problem* p) {
  FclOptions options;
  options.sphere_prefilter = false;
  p->acm = ComputeAllowedCollisionMatrix(*p->robot);
  options.acm = p->acm;
  auto checker = FclCollisionChecker::Create(*p->robot, p->scene, options);
  VRC_CHECK(checker.ok()) << checker.status();
  Rng rng(1);
  Eigen::VectorXd q(p->robot->num_positions());
  while (p->free.size() < 2048 || p->colliding.size() < 2048) {
    for (int j = 0; j < q.size(); ++j) {
      q[j] = rng.Uniform(p->robot->limits()[j].lower, p->robot->limits()[j].upper);
    }
    auto& bucket = *(*checker)->IsConfigurationFree(q) ? p->free : p->colliding;
    if (bucket.size() < 2048) bucket.push_back(q);
  }
}

Problem* PickPlace() {
  static Problem* const p = [] {
    auto* problem = new Problem;
    const scene::Scenario scenario = vrc::testing::PickPlaceScenario();
    problem->robot = vrc::testing::PickPlaceRobot(scenario);
    problem->scene = scenario.scene;
    Sample(problem);
    return problem;
  }();
  return p;
}

Problem* PandaBox() {
  static Problem* const p = []() -> Problem* {
    const std::string shared = std::string(VRC_SOURCE_DIR) + "/../shared";
    const std::string urdf = shared + "/robots/moveit_resources_panda_description/urdf/panda.urdf";
    const std::string scene_file = shared + "/benchmarks/motionbenchmaker/panda/box/scene0001.yaml";
    if (!std::filesystem::exists(urdf) || !std::filesystem::exists(scene_file)) return nullptr;
    auto* problem = new Problem;
    model::LoadOptions load;
    load.package_paths = {shared + "/robots"};
    load.tip_link = "panda_link8";
    auto robot = model::RobotModel::LoadUrdfFile(urdf, load);
    VRC_CHECK(robot.ok()) << robot.status();
    problem->robot = std::make_unique<model::RobotModel>(*std::move(robot));
    auto scene = scene::LoadMoveItSceneFile(scene_file);
    VRC_CHECK(scene.ok()) << scene.status();
    problem->scene = scene->scene;
    Sample(problem);
    return problem;
  }();
  return p;
}

void BM_Query(benchmark::State& state, Problem* (*problem)(), bool free, bool prefilter) {
  Problem* p = problem();
  if (p == nullptr) {
    state.SkipWithError("no ../shared robots or benchmarks");
    return;
  }
  FclOptions options;
  options.acm = p->acm;
  options.sphere_prefilter = prefilter;
  auto checker = FclCollisionChecker::Create(*p->robot, p->scene, options);
  VRC_CHECK(checker.ok()) << checker.status();
  const std::vector<Eigen::VectorXd>& qs = free ? p->free : p->colliding;
  size_t i = 0;
  SpherePrefilterStats s;
  const auto add = [&s](const SpherePrefilterStats& more) {
    s.world_asked += more.world_asked;
    s.world_proven_free += more.world_proven_free;
    s.self_asked += more.self_asked;
    s.self_proven_free += more.self_proven_free;
  };
  for (auto _ : state) {
    const bool verdict = *(*checker)->IsConfigurationFree(qs[i]);
    VRC_CHECK(verdict == free);
    if (++i == qs.size()) {
      // A fresh checker for the next round, without the self-pair verdicts of this one (they
      // would answer every self pair of the repeated configurations).
      state.PauseTiming();
      add((*checker)->sphere_prefilter_stats());
      *checker = (*checker)->Clone();
      i = 0;
      state.ResumeTiming();
    }
  }
  add((*checker)->sphere_prefilter_stats());
  const double asked = static_cast<double>(s.world_asked + s.self_asked);
  if (asked > 0) {
    state.counters["skipped"] = (s.world_proven_free + s.self_proven_free) / asked;
  }
}

void BM_BuildSpheres(benchmark::State& state, Problem* (*problem)()) {
  Problem* p = problem();
  if (p == nullptr) {
    state.SkipWithError("no ../shared robots or benchmarks");
    return;
  }
  // Alternating paddings, so that every build misses the cache of the last robot's spheres.
  double padding_m = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(BuildSphereModel(*p->robot, p->scene, padding_m));
    padding_m = padding_m == 0 ? 1e-3 : 0;
  }
}

BENCHMARK_CAPTURE(BM_Query, pick_place_free_fcl, &PickPlace, true, false);
BENCHMARK_CAPTURE(BM_Query, pick_place_free_spheres, &PickPlace, true, true);
BENCHMARK_CAPTURE(BM_Query, pick_place_contact_fcl, &PickPlace, false, false);
BENCHMARK_CAPTURE(BM_Query, pick_place_contact_spheres, &PickPlace, false, true);
BENCHMARK_CAPTURE(BM_Query, panda_box_free_fcl, &PandaBox, true, false);
BENCHMARK_CAPTURE(BM_Query, panda_box_free_spheres, &PandaBox, true, true);
BENCHMARK_CAPTURE(BM_Query, panda_box_contact_fcl, &PandaBox, false, false);
BENCHMARK_CAPTURE(BM_Query, panda_box_contact_spheres, &PandaBox, false, true);
BENCHMARK_CAPTURE(BM_BuildSpheres, pick_place, &PickPlace)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_BuildSpheres, panda_box, &PandaBox)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace vrc::collision

BENCHMARK_MAIN();
