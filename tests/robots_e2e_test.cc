// One planner for two robots (planner --robots), real binaries on loopback (port 0, --plaintext):
// the example list data/cells/two-arms.yaml (the bundled arm twice, arm_left and arm_right) with
// its box addresses replaced by two machine boxes here, each on a virtual CAN bus
// (its own candump log), both robots' collision checks on one collisiond pod. `hmi plan/move
// --robot-name` picks the robot; each box must receive only its robot's trajectory (read back as
// the SETMOVE frames of its log) and end where that robot's plan ends. Also: the example list
// starts a planner as it is, and the planner refuses --robots with the single-robot flags. A shared
// cell (data/cells/shared-table.yaml): a motion that would cross the other arm's running one is
// refused and its box gets nothing; two that do not cross run at once.
#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "internal/canbus/candump.h"
#include "internal/drives/powercube_protocol.h"
#include "internal/testing/service_process.h"
#include "vrc/v1/machinebox.grpc.pb.h"

namespace vrc {
namespace {

using testing::Bin;
using testing::Exec;
using testing::ExecResult;
using ::testing::HasSubstr;

// The scenario's A (data/scenarios/pick-place.yaml), where both simulated arms start.
const std::string kA = "1.5707963267948966,0.5226,1.2266,0,1.3923926535897935,0";
const std::string kTurned = "1.5707963267948966,0,0,0,0,0";
const std::string kBesideA = "1.3,0.5226,1.2266,0,1.3924,0";

std::string ShareDir() { return std::string(VRC_BINARY_DIR) + "/share/vrc"; }

// SETMOVE (FSTEP) frames in a box's candump log: the setpoints it sent its modules.
int SetMoveFrames(const std::string& log) {
  absl::StatusOr<std::vector<canbus::LoggedFrame>> frames = canbus::ReadCandumpFile(log);
  if (!frames.ok()) return 0;  // nothing logged yet
  int n = 0;
  for (const canbus::LoggedFrame& f : *frames) {
    absl::StatusOr<drives::powercube::Request> r = drives::powercube::DecodeRequest(f.timed.frame);
    if (r.ok() && !r->broadcast && !r->query &&
        r->command == drives::powercube::Command::kSetMove &&
        r->sub == static_cast<uint8_t>(drives::powercube::MotionType::kFStep)) {
      ++n;
    }
  }
  return n;
}

struct Box {
  std::string log;
  std::unique_ptr<testing::ServiceProcess> process;
};

class RobotsEndToEnd : public ::testing::Test {
 protected:
  // The robot list (in share/vrc/cells/) and where both simulated arms start.
  virtual std::string ListFile() const { return "two-arms.yaml"; }
  virtual std::string InitialJoints() const { return kA; }
  // collisiond --robot (""; the pod's default).
  virtual std::string PodRobot() const { return ""; }

  void SetUp() override {
    const std::string dir = absl::StrCat(::testing::TempDir(), "/robots_e2e.", getpid());
    std::filesystem::create_directories(dir);
    std::vector<std::string> pod_args = {"--plaintext", "--listen", "127.0.0.1:0",
                                         "--metrics-listen", "none"};
    if (!PodRobot().empty()) pod_args.insert(pod_args.end(), {"--robot", PodRobot()});
    auto pod = testing::ServiceProcess::Start(Bin("collisiond"), pod_args);
    ASSERT_TRUE(pod.ok()) << pod.status();
    pod_ = *std::move(pod);
    for (const char* name : {"left", "right"}) {
      Box box;
      box.log = absl::StrCat(dir, "/", name, ".candump");
      std::remove(box.log.c_str());
      auto process = testing::ServiceProcess::Start(
          Bin("machinebox"),
          {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none", "--can", "virtual",
           "--can-log", box.log, "--stall-cycles", "4", "--initial-joints", InitialJoints()});
      ASSERT_TRUE(process.ok()) << process.status();
      box.process = *std::move(process);
      boxes_.push_back(std::move(box));
    }
    // The example list the README shows (data/cells/two-arms.yaml), with the boxes' ports and its
    // relative robot path made absolute for its copy here.
    const std::string example = testing::ReadFile(ShareDir() + "/cells/" + ListFile());
    ASSERT_FALSE(example.empty());
    const std::string list =
        absl::StrReplaceAll(example, {{"127.0.0.1:50071", boxes_[0].process->address()},
                                      {"127.0.0.1:50072", boxes_[1].process->address()},
                                      {"../robots/", ShareDir() + "/robots/"}});
    robots_yaml_ = dir + "/robots.yaml";
    std::ofstream(robots_yaml_) << list;
    auto planner = testing::ServiceProcess::Start(
        Bin("planner"),
        {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none", "--robots",
         robots_yaml_, "--collision", "batch", "--collision-target", "ipv4:" + pod_->address()});
    ASSERT_TRUE(planner.ok()) << planner.status();
    planner_ = *std::move(planner);
  }

  std::string Hmi(const std::string& command, const std::string& flags) const {
    return Bin("hmi") + " " + command + " --plaintext --planner " + planner_->address() +
           " --scenario pick-place " + flags + " 2>&1";
  }

  // The measured joints of box `i` once its arm is at rest (polled; the bound only ends a hung
  // test).
  std::vector<double> RestOf(size_t i) {
    auto stub = v1::MachineBoxService::NewStub(
        grpc::CreateChannel(boxes_[i].process->address(), grpc::InsecureChannelCredentials()));
    std::vector<double> measured;
    for (int k = 0; k < 2400; ++k) {
      grpc::ClientContext c;
      c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
      v1::MachineBoxState s;
      EXPECT_TRUE(stub->GetState(&c, v1::GetStateRequest(), &s).ok());
      bool rest = s.measured().values_size() == s.setpoint().values_size();
      for (int j = 0; rest && j < s.measured().values_size(); ++j) {
        rest = std::abs(s.measured().values(j) - s.setpoint().values(j)) <= 0.001;
      }
      measured.assign(s.measured().values().begin(), s.measured().values().end());
      if (rest) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(25));
    }
    return measured;
  }

  // Moves `robot` to `goal` (PTP); box `index` must play it and the other box nothing.
  void MoveOnlyThatBox(const std::string& robot, size_t index, const std::string& goal) {
    const size_t other = 1 - index;
    const int before = SetMoveFrames(boxes_[index].log);
    const int other_before = SetMoveFrames(boxes_[other].log);
    const std::string out = ::testing::TempDir() + "/robots_e2e_" + robot + ".json";
    const ExecResult run = Exec(Hmi("move", "--robot-name " + robot + " --type ptp --goal-joints " +
                                                goal + " --out " + out + " --quiet"));
    ASSERT_EQ(run.exit_code, 0) << run.out;
    EXPECT_THAT(run.out, HasSubstr("executed on machine box " + boxes_[index].process->address()));
    const std::vector<double> rest = RestOf(index);
    EXPECT_GT(SetMoveFrames(boxes_[index].log), before) << robot << ": nothing on its bus";
    EXPECT_EQ(SetMoveFrames(boxes_[other].log), other_before)
        << robot << "'s move reached the other robot's bus";
    // The box ends where the plan ends.
    const nlohmann::json plan = nlohmann::json::parse(testing::ReadFile(out));
    const nlohmann::json& last = plan["trajectory"]["points"].back()["positions"];
    ASSERT_EQ(rest.size(), last.size());
    for (size_t j = 0; j < rest.size(); ++j) {
      EXPECT_NEAR(rest[j], last[j].get<double>(), 0.005) << robot << " joint " << j;
    }
  }

  std::unique_ptr<testing::ServiceProcess> pod_;
  std::vector<Box> boxes_;
  std::string robots_yaml_;
  std::unique_ptr<testing::ServiceProcess> planner_;
};

TEST_F(RobotsEndToEnd, EachRobotMovesOnlyItsOwnBox) {
  MoveOnlyThatBox("arm_left", 0, kTurned);
  MoveOnlyThatBox("arm_right", 1, kBesideA);
  // The left arm stayed where its own move left it.
  const std::vector<double> left = RestOf(0);
  EXPECT_NEAR(left[1], 0.0, 0.005);
}

TEST_F(RobotsEndToEnd, PlanNamesItsRobotAndStatusShowsBoth) {
  const ExecResult plan =
      Exec(Hmi("plan", "--robot-name arm_right --type ptp --goal-joints " + kBesideA + " --json"));
  ASSERT_EQ(plan.exit_code, 0) << plan.out;
  EXPECT_TRUE(nlohmann::json::parse(plan.out)["success"].get<bool>());

  const ExecResult unnamed = Exec(Hmi("plan", "--type ptp --goal-joints " + kBesideA));
  EXPECT_EQ(unnamed.exit_code, 1) << unnamed.out;
  EXPECT_THAT(unnamed.out, HasSubstr("robot_name is empty and the planner serves 2 robots: name "
                                     "one of arm_left, arm_right"));
  const ExecResult unknown =
      Exec(Hmi("plan", "--robot-name arm_middle --type ptp --goal-joints " + kBesideA));
  EXPECT_EQ(unknown.exit_code, 1) << unknown.out;
  EXPECT_THAT(unknown.out, HasSubstr("'arm_middle' is not a robot of this planner"));
  EXPECT_EQ(SetMoveFrames(boxes_[0].log) + SetMoveFrames(boxes_[1].log), 0);

  const std::string status = Bin("hmi") + " status --plaintext --planner " + planner_->address() +
                             " --collisiond " + pod_->address();
  const ExecResult json = Exec(status + " --json");
  ASSERT_EQ(json.exit_code, 0) << json.out;
  const nlohmann::json j = nlohmann::json::parse(json.out);
  const nlohmann::json& robots = j["services"][0]["details"]["robots"];
  ASSERT_EQ(robots.size(), 2u) << j.dump();
  EXPECT_EQ(robots[0]["name"], "arm_left");
  EXPECT_EQ(robots[1]["name"], "arm_right");
  EXPECT_EQ(robots[0]["machinebox"], boxes_[0].process->address());
  EXPECT_EQ(robots[1]["machinebox"], boxes_[1].process->address());
  EXPECT_EQ(robots[1]["collision_target"], "ipv4:" + pod_->address());
  EXPECT_EQ(j["services"][0]["robot"], "arm_left");  // the single-robot fields: the first
  const ExecResult text = Exec(status);
  EXPECT_EQ(text.exit_code, 0) << text.out;
  EXPECT_THAT(text.out, HasSubstr("robot arm_left (powercube6, 6 joints, tip tool)"));
  EXPECT_THAT(text.out, HasSubstr("robot arm_right (powercube6, 6 joints, tip tool)"));
  const ExecResult named = Exec(status + " --robot-name arm_right --json");
  EXPECT_EQ(named.exit_code, 0) << named.out;
  EXPECT_EQ(nlohmann::json::parse(named.out)["services"][0]["robot"], "arm_right");
  const ExecResult missing = Exec(status + " --robot-name arm_middle");
  EXPECT_EQ(missing.exit_code, 1) << missing.out;
  EXPECT_THAT(missing.out, HasSubstr("--robot-name arm_middle: the planner serves arm_left, "
                                     "arm_right"));
}

// Two arms in one cell (data/cells/shared-table.yaml: facing each other 0.9 m apart), both from
// the upright zero configuration. A positive joint_2 leans an arm towards the other (its base's
// +x); leaning 1.2 rad it reaches the other's upright body.
const std::string kSideways = "1.5707963267948966,1.2,0,0,0,0";

class CellEndToEnd : public RobotsEndToEnd {
 protected:
  std::string ListFile() const override { return "shared-table.yaml"; }
  std::string InitialJoints() const override { return "0,0,0,0,0,0"; }
  std::string PodRobot() const override { return "none"; }  // it gets the model from the planner

  // The list's robot, tip and TCP in no scene: a scenario file of the test's own.
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(RobotsEndToEnd::SetUp());
    scenario_ = robots_yaml_ + ".scenario.yaml";
    std::ofstream(scenario_) << "name: empty-cell\nrobot: " << ShareDir()
                             << "/robots/powercube6/powercube6.urdf\ntip_link: tool\n"
                             << "tcp: {xyz: [0, 0, 0.095], rpy: [3.141592653589793, 0, 0]}\n"
                             << "start_joints: [0, 0, 0, 0, 0, 0]\n"
                             << "goal_joints: [0, 0, 0, 0, 0, 0]\n";
  }

  // hmi move of `robot` to `goal` (PTP) in that scenario.
  ExecResult Move(const std::string& robot, const std::string& goal, double velocity_scaling) {
    return Exec(Bin("hmi") + " move --plaintext --planner " + planner_->address() + " --scenario " +
                scenario_ + " --type ptp --robot-name " + robot + " --goal-joints " + goal +
                " --velocity-scaling " + std::to_string(velocity_scaling) + " --quiet 2>&1");
  }

  // Starts arm_left's slow move to `goal` on a thread and returns once its box plays it.
  void StartLeft(const std::string& goal) {
    left_ = std::thread([this, goal] {
      left_result_ = Move("arm_left", goal, 0.25);
      left_done_ = true;
    });
    for (int k = 0; k < 400 && SetMoveFrames(boxes_[0].log) == 0 && !left_done_; ++k) {
      std::this_thread::sleep_for(std::chrono::milliseconds(25));
    }
    ASSERT_GT(SetMoveFrames(boxes_[0].log), 0)
        << "arm_left does not move: " << (left_done_ ? left_result_.out : "");
  }
  void TearDown() override {
    if (left_.joinable()) left_.join();
  }

  std::string scenario_;
  std::thread left_;
  std::atomic<bool> left_done_{false};
  ExecResult left_result_;
};

TEST_F(CellEndToEnd, AMotionThatWouldCrossTheRunningOneIsRefusedAndNothingMoves) {
  // Both lean 0.7 rad towards each other: their arms would cross above the table's middle.
  ASSERT_NO_FATAL_FAILURE(StartLeft("0,0.7,0,0,0,0"));
  const ExecResult right = Move("arm_right", "0,0.7,0,0,0,0", 1.0);
  EXPECT_FALSE(left_done_) << "arm_left's motion ended before arm_right asked";
  EXPECT_EQ(right.exit_code, 1) << right.out;
  EXPECT_THAT(right.out, HasSubstr("robot arm_right would touch arm_left at t="));
  EXPECT_THAT(right.out, HasSubstr("; arm_left's motion ends in ")) << right.out;
  EXPECT_EQ(SetMoveFrames(boxes_[1].log), 0) << "arm_right's box got frames";
  left_.join();
  EXPECT_EQ(left_result_.exit_code, 0) << left_result_.out;
}

TEST_F(CellEndToEnd, MotionsThatDoNotCrossRunAtOnce) {
  // Both turn a quarter turn to their left while leaning (world +y for arm_left, -y for
  // arm_right): their tips pass at least 0.7 m apart.
  ASSERT_NO_FATAL_FAILURE(StartLeft(kSideways));
  const ExecResult right = Move("arm_right", kSideways, 1.0);
  EXPECT_EQ(right.exit_code, 0) << right.out;
  EXPECT_FALSE(left_done_) << "arm_left's motion ended before arm_right's: not at once";
  EXPECT_GT(SetMoveFrames(boxes_[1].log), 0);
  left_.join();
  EXPECT_EQ(left_result_.exit_code, 0) << left_result_.out;
  EXPECT_NEAR(RestOf(1)[1], 1.2, 0.005);
}

TEST_F(CellEndToEnd, AnArmThatHasNotMovedIsAnObstacleWhereItsBoxMeasuresIt) {
  // arm_right leaning all the way over reaches arm_left's upright body.
  const ExecResult right = Move("arm_right", "0,1.2,0,0,0,0", 1.0);
  EXPECT_EQ(right.exit_code, 1) << right.out;
  EXPECT_THAT(right.out, HasSubstr("robot arm_right would touch arm_left at t="));
  EXPECT_THAT(right.out, HasSubstr("; arm_left is at rest there")) << right.out;
  EXPECT_EQ(SetMoveFrames(boxes_[1].log), 0) << "arm_right's box got frames";
}

// The example list the README shows (data/cells/two-arms.yaml) starts a planner; its boxes are
// only asked when a request executes.
TEST(RobotsListTest, TheExampleListStartsAPlannerOfTwoRobots) {
  auto planner = testing::ServiceProcess::Start(
      Bin("planner"), {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none",
                       "--robots", ShareDir() + "/cells/two-arms.yaml"});
  ASSERT_TRUE(planner.ok()) << planner.status();
  const ExecResult status =
      Exec(Bin("hmi") + " status --plaintext --planner " + (*planner)->address() + " --json");
  ASSERT_EQ(status.exit_code, 0) << status.out;
  const nlohmann::json robots =
      nlohmann::json::parse(status.out)["services"][0]["details"]["robots"];
  ASSERT_EQ(robots.size(), 2u);
  EXPECT_EQ(robots[0]["machinebox"], "127.0.0.1:50071");
  EXPECT_EQ(robots[1]["machinebox"], "127.0.0.1:50072");
}

TEST(RobotsListTest, TheListAndTheSingleRobotFlagsTogetherAreRefused) {
  const std::string list = ShareDir() + "/cells/two-arms.yaml";
  for (const std::string& flag :
       {std::string("--robot x.urdf"), std::string("--scenario pick-place"),
        std::string("--machinebox 127.0.0.1:1"), std::string("--tcp 0,0,0,0,0,0")}) {
    const ExecResult run = Exec(Bin("planner") + " --plaintext --listen 127.0.0.1:0 " +
                                "--metrics-listen none --robots " + list + " " + flag + " 2>&1");
    EXPECT_EQ(run.exit_code, 2) << flag << ": " << run.out;
    EXPECT_THAT(run.out,
                HasSubstr("--robots " + list + " and --" + flag.substr(2, flag.find(' ') - 2)))
        << run.out;
  }
  const ExecResult bad = Exec(Bin("planner") + " --plaintext --listen 127.0.0.1:0 " +
                              "--metrics-listen none --robots /nonexistent.yaml 2>&1");
  EXPECT_EQ(bad.exit_code, 2) << bad.out;
  EXPECT_THAT(bad.out, HasSubstr("robot list file '/nonexistent.yaml' not found"));
}

}  // namespace
}  // namespace vrc
