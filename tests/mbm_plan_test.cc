// MotionBenchMaker's problems (../shared/benchmarks/motionbenchmaker/panda, MoveIt's own YAML)
// planned end to end by the real hmi: `hmi plan --local --moveit-scene --moveit-request` with the
// default type (connect), its trajectory re-checked on a checker of our own built from the files
// apart from the cli's loader; the same problem through a real planner (`hmi plan --planner`)
// gives the same trajectory; a planner holding the fingers elsewhere is refused by the model
// hash; bad files and a request for another group are refused naming the file and the key.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "internal/collision/fcl_checker.h"
#include "internal/scene/moveit_scene.h"
#include "internal/testing/service_process.h"
#include "internal/testing/test_robots.h"

namespace vrc {
namespace {

using testing::Bin;
using testing::Exec;
using testing::ExecResult;
using ::testing::HasSubstr;

const char kHeldFingers[] = "panda_finger_joint1=0.065,panda_finger_joint2=0.065";

class MbmPlanTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!testing::HavePanda()) GTEST_SKIP() << "no Panda at " << testing::PandaUrdfPath();
    if (!std::filesystem::is_directory(testing::MotionBenchMakerPandaDir() + "/box")) {
      GTEST_SKIP() << "no MotionBenchMaker problems at " << testing::MotionBenchMakerPandaDir();
    }
  }
  static std::string RobotFlags() {
    return " --robot " + testing::PandaUrdfPath() + " --srdf " + testing::PandaSrdfPath() +
           " --package-path " + testing::PandaRobotsDir();
  }
  static std::string File(const std::string& family, const std::string& kind,
                          const std::string& number) {
    return testing::MotionBenchMakerPandaDir() + "/" + family + "/" + kind + number + ".yaml";
  }
  static std::string ProblemFlags(const std::string& family, const std::string& number) {
    return " --moveit-scene " + File(family, "scene", number) + " --moveit-request " +
           File(family, "request", number);
  }
};

std::vector<Eigen::VectorXd> TrajectoryPositions(const nlohmann::json& j) {
  std::vector<Eigen::VectorXd> out;
  for (const auto& point : j["trajectory"]["points"]) {
    const std::vector<double> v = point["positions"].get<std::vector<double>>();
    out.push_back(Eigen::Map<const Eigen::VectorXd>(v.data(), v.size()));
  }
  return out;
}

// Plans box/0001 and bookshelf_small/0001 with `hmi plan --local` and checks the trajectory on a
// checker built here from the scene file and the Panda with the request's fingers.
TEST_F(MbmPlanTest, LocalPlansAreFreeOnAnIndependentChecker) {
  auto robot = testing::LoadPanda("panda_arm",
                                  {{"panda_finger_joint1", 0.065}, {"panda_finger_joint2", 0.065}});
  ASSERT_TRUE(robot.ok()) << robot.status();
  for (const std::string family : {"box", "bookshelf_small"}) {
    SCOPED_TRACE(family);
    const ExecResult run = Exec(Bin("hmi") + " plan --local" + RobotFlags() +
                                ProblemFlags(family, "0001") + " --json");
    ASSERT_EQ(run.exit_code, 0) << run.out;
    const nlohmann::json j = nlohmann::json::parse(run.out);
    ASSERT_TRUE(j["success"].get<bool>()) << j.dump();
    EXPECT_EQ(j["provenance"]["planner"]["type"], "connect");
    EXPECT_EQ(j["trajectory"]["joint_names"].size(), 7u);

    absl::StatusOr<scene::MoveItScene> moveit =
        scene::LoadMoveItSceneFile(File(family, "scene", "0001"));
    ASSERT_TRUE(moveit.ok()) << moveit.status();
    absl::StatusOr<scene::MoveItRequest> request =
        scene::LoadMoveItRequestFile(File(family, "request", "0001"));
    ASSERT_TRUE(request.ok()) << request.status();
    auto checker = collision::FclCollisionChecker::Create(*robot, moveit->scene);
    ASSERT_TRUE(checker.ok()) << checker.status();
    EXPECT_EQ(j["provenance"]["model_hash"].get<std::string>(), (*checker)->checker_hash());
    auto start = scene::SplitJointValues(*robot, request->start_joint_positions, "start");
    ASSERT_TRUE(start.ok()) << start.status();
    auto goal = scene::SplitJointValues(*robot, request->goals[0].joint_positions, "goal");
    ASSERT_TRUE(goal.ok()) << goal.status();

    const std::vector<Eigen::VectorXd> points = TrajectoryPositions(j);
    ASSERT_GE(points.size(), 2u);
    EXPECT_TRUE(points.front().isApprox(start->q, 1e-9)) << points.front().transpose();
    EXPECT_TRUE(points.back().isApprox(goal->q, 1e-6)) << points.back().transpose();
    for (size_t k = 0; k < points.size(); ++k) {
      EXPECT_TRUE(robot->CheckConfiguration(points[k]).ok())
          << robot->CheckConfiguration(points[k]);
      if (k > 0) {
        absl::StatusOr<bool> free = (*checker)->IsMotionFree(points[k - 1], points[k], 0.0025);
        ASSERT_TRUE(free.ok()) << free.status();
        EXPECT_TRUE(*free) << "between points " << k - 1 << " and " << k;
      }
    }
  }
}

// The planner started with the same robot (group and held fingers) plans the same trajectory;
// one holding the fingers at their default is refused by the model hash.
TEST_F(MbmPlanTest, ThroughThePlannerAsLocal) {
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> planner = testing::ServiceProcess::Start(
      Bin("planner"),
      {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none", "--robot",
       testing::PandaUrdfPath(), "--srdf", testing::PandaSrdfPath(), "--group", "panda_arm",
       "--package-path", testing::PandaRobotsDir(), "--held-joints", kHeldFingers});
  ASSERT_TRUE(planner.ok()) << planner.status();
  const std::string flags = RobotFlags() + ProblemFlags("box", "0001") + " --json";
  const ExecResult remote =
      Exec(Bin("hmi") + " plan --quiet --planner " + (*planner)->address() + flags);
  ASSERT_EQ(remote.exit_code, 0) << remote.out;
  const ExecResult local = Exec(Bin("hmi") + " plan --local" + flags);
  ASSERT_EQ(local.exit_code, 0) << local.out;
  const nlohmann::json r = nlohmann::json::parse(remote.out);
  const nlohmann::json l = nlohmann::json::parse(local.out);
  ASSERT_TRUE(r["success"].get<bool>()) << r.dump();
  EXPECT_EQ(r["provenance"], l["provenance"]);
  EXPECT_EQ(r["tree_size"], l["tree_size"]);
  EXPECT_EQ(r["collision_queries"], l["collision_queries"]);
  EXPECT_EQ(r["trajectory"]["points"].size(), l["trajectory"]["points"].size());
  const std::vector<Eigen::VectorXd> rp = TrajectoryPositions(r), lp = TrajectoryPositions(l);
  ASSERT_EQ(rp.size(), lp.size());
  for (size_t k = 0; k < rp.size(); ++k) EXPECT_EQ(rp[k], lp[k]) << "point " << k;

  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> closed = testing::ServiceProcess::Start(
      Bin("planner"), {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none",
                       "--robot", testing::PandaUrdfPath(), "--srdf", testing::PandaSrdfPath(),
                       "--group", "panda_arm", "--package-path", testing::PandaRobotsDir()});
  ASSERT_TRUE(closed.ok()) << closed.status();
  const ExecResult refused =
      Exec(Bin("hmi") + " plan --quiet --planner " + (*closed)->address() + flags + " 2>&1");
  EXPECT_NE(refused.exit_code, 0) << refused.out;
  EXPECT_THAT(refused.out, HasSubstr("does not match the planner's robot"));
}

TEST_F(MbmPlanTest, BadFilesAndAnotherGroupAreRefused) {
  const ExecResult group = Exec(Bin("hmi") + " plan --local --quiet" + RobotFlags() +
                                " --group hand" + ProblemFlags("box", "0001") + " 2>&1");
  EXPECT_EQ(group.exit_code, 2);
  EXPECT_THAT(group.out, HasSubstr("moveit request file '" + File("box", "request", "0001") +
                                   "': group_name 'panda_arm' is not the --group 'hand'"));

  const std::string bad = ::testing::TempDir() + "/mbm_plan_test_bad_scene.yaml";
  std::ofstream(bad) << "world:\n  collision_objects:\n    - id: wall\n      primitives:\n"
                        "        - {type: box, dimensions: [1, -2, 3]}\n"
                        "      primitive_poses:\n        - {position: [0, 0, 0]}\n";
  const ExecResult scene =
      Exec(Bin("hmi") + " plan --local --quiet" + RobotFlags() + " --moveit-scene " + bad +
           " --moveit-request " + File("box", "request", "0001") + " 2>&1");
  EXPECT_EQ(scene.exit_code, 2);
  EXPECT_THAT(scene.out, HasSubstr("moveit scene file '" + bad + "'"));
  EXPECT_THAT(scene.out, HasSubstr("world.collision_objects[0].primitives[0].dimensions"));

  const ExecResult missing =
      Exec(Bin("hmi") + " plan --local --quiet" + RobotFlags() + " --moveit-scene " +
           File("box", "scene", "0001") + " --moveit-request /nonexistent/request.yaml 2>&1");
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_THAT(missing.out, HasSubstr("/nonexistent/request.yaml"));
}

}  // namespace
}  // namespace vrc
