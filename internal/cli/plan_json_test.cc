#include "internal/cli/plan_json.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

namespace vrc::cli {
namespace {

using ::testing::HasSubstr;

planning::PlanResult TwoPointPlan() {
  planning::PlanResult result;
  result.trajectory.joint_names = {"a1", "a2"};
  interpolation::TrajectoryPoint p0, p1;
  p0.time_from_start_s = 0;
  p0.positions = Eigen::Vector2d(0.1, -0.2);
  p0.velocities = Eigen::Vector2d(0, 0);
  p1.time_from_start_s = 0.025;
  p1.positions = Eigen::Vector2d(0.1 + 1e-12, -0.2 / 3);
  p1.velocities = Eigen::Vector2d(1.0 / 3, -2.5);
  result.trajectory.points = {p0, p1};
  result.stats.tree_size = 7;
  return result;
}

TEST(PlanJsonTest, WhatPlanToJsonWritesReadsBackBitForBit) {
  planning::PlanRequest request;
  request.timing.cycle_s = 0.025;
  const planning::PlanResult plan = TwoPointPlan();
  const nlohmann::json j = PlanToJson(request, plan, "hash");
  EXPECT_TRUE(j["success"].get<bool>());
  EXPECT_EQ(j["tree_size"], 7);
  EXPECT_EQ(j["provenance"]["model_hash"], "hash");
  EXPECT_FALSE(j.contains("remote_calls"));  // in-process: no transport counters

  absl::StatusOr<PlanFileTrajectory> read = ParsePlanTrajectory(j.dump(1), "plan.json");
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->cycle_s, 0.025);
  EXPECT_EQ(read->trajectory.joint_names, plan.trajectory.joint_names);
  ASSERT_EQ(read->trajectory.points.size(), 2u);
  for (size_t k = 0; k < 2; ++k) {
    const interpolation::TrajectoryPoint& a = plan.trajectory.points[k];
    const interpolation::TrajectoryPoint& b = read->trajectory.points[k];
    EXPECT_EQ(b.time_from_start_s, a.time_from_start_s);
    EXPECT_EQ(b.positions, a.positions);  // exact: nlohmann writes doubles round-trippably
    EXPECT_EQ(b.velocities, a.velocities);
    EXPECT_EQ(b.accelerations.size(), 0);  // not written, read as absent
  }
}

TEST(PlanJsonTest, ARemotePlanCarriesItsTransportCounters) {
  planning::PlanResult plan = TwoPointPlan();
  plan.stats.remote_calls = 3;
  plan.stats.bytes_sent = 100;
  const nlohmann::json j = PlanToJson(planning::PlanRequest(), plan, "h");
  EXPECT_EQ(j["remote_calls"], 3);
  EXPECT_EQ(j["bytes_sent"], 100);
}

TEST(PlanJsonTest, AFailedPlanIsWrittenWithItsErrorAndRefusedByTheReader) {
  const absl::StatusOr<planning::PlanResult> failed =
      absl::ResourceExhaustedError("no path within Kmax");
  const nlohmann::json j = PlanToJson(planning::PlanRequest(), failed, "h");
  EXPECT_FALSE(j["success"].get<bool>());
  EXPECT_EQ(j["error"], "RESOURCE_EXHAUSTED: no path within Kmax");
  absl::StatusOr<PlanFileTrajectory> read = ParsePlanTrajectory(j.dump(), "f.json");
  EXPECT_EQ(read.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(read.status().message(),
              HasSubstr("f.json: the plan failed (RESOURCE_EXHAUSTED: no path within Kmax)"));
}

TEST(PlanJsonTest, ABareTrajectoryObjectAndNullsAsNaN) {
  absl::StatusOr<PlanFileTrajectory> read = ParsePlanTrajectory(
      R"({"points": [{"time_from_start_s": 0, "positions": [0.5, null],
                       "accelerations": [1, 2]}]})",
      "t.json");
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->cycle_s, 0);
  EXPECT_TRUE(read->trajectory.joint_names.empty());
  ASSERT_EQ(read->trajectory.points.size(), 1u);
  const interpolation::TrajectoryPoint& p = read->trajectory.points[0];
  EXPECT_EQ(p.positions[0], 0.5);
  EXPECT_TRUE(std::isnan(p.positions[1]));
  EXPECT_EQ(p.velocities.size(), 0);
  EXPECT_EQ(p.accelerations, Eigen::Vector2d(1, 2));
}

TEST(PlanJsonTest, MalformedFilesAreRefusedNamingPathAndField) {
  struct Case {
    const char* text;
    const char* message;
  };
  const Case cases[] = {
      {"[1, 2]", "p.json: not a JSON object"},
      {"{not json", "p.json: not a JSON object"},
      {R"({"trajectory": {}})", "p.json: no trajectory.points array"},
      {R"({"points": [{"positions": [1]}]})",
       "p.json: trajectory.points[0] has no time_from_start_s"},
      {R"({"points": [{"time_from_start_s": 0, "positions": 1}]})",
       "p.json: trajectory.points[0].positions is not a list"},
      {R"({"points": [{"time_from_start_s": 0}, {"time_from_start_s": 1, "velocities": ["x"]}]})",
       "p.json: trajectory.points[1].velocities has a non-number"},
      {R"({"joint_names": "a1", "points": []})", "p.json: trajectory.joint_names not a list"},
      {R"({"joint_names": [1], "points": []})",
       "p.json: trajectory.joint_names has a non-string entry"},
  };
  for (const Case& c : cases) {
    absl::StatusOr<PlanFileTrajectory> read = ParsePlanTrajectory(c.text, "p.json");
    EXPECT_EQ(read.status().code(), absl::StatusCode::kInvalidArgument) << c.text;
    EXPECT_EQ(read.status().message(), c.message) << c.text;
  }
}

TEST(PlanJsonTest, AFileThatCannotBeReadIsNotFound) {
  const std::string path = ::testing::TempDir() + "/plan_json_test_missing.json";
  absl::StatusOr<PlanFileTrajectory> read = ReadPlanTrajectory(path);
  EXPECT_EQ(read.status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(read.status().message(), "cannot read " + path);

  const std::string present = ::testing::TempDir() + "/plan_json_test_present.json";
  std::ofstream(present) << R"({"points": [{"time_from_start_s": 0, "positions": [1]}]})";
  absl::StatusOr<PlanFileTrajectory> ok = ReadPlanTrajectory(present);
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_EQ(ok->trajectory.points.size(), 1u);
}

}  // namespace
}  // namespace vrc::cli
