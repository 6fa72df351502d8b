// A planner serving several robots (planner --robots): the bundled arm twice under two names and
// TCPs, and MoveIt's Panda with its SRDF when ../shared/robots holds it. Every request names its
// robot, plans with that robot's model, and executes only on that robot's machine box.
#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "internal/cli/problem.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/collision/fcl_checker.h"
#include "internal/common/check.h"
#include "internal/common/mutex.h"
#include "internal/planner_service/plan_convert.h"
#include "internal/planner_service/planner_service.h"
#include "internal/rpc/convert.h"
#include "internal/testing/test_robots.h"
#include "prometheus/registry.h"

namespace vrc::rpc {
namespace {

using ::testing::HasSubstr;

// A machine box that records what it was asked to play; its arm rests at `measured`.
class RecordingBox final : public planner::MachineBoxPort {
 public:
  RecordingBox(std::string address, std::vector<std::string> joint_names,
               std::vector<double> measured)
      : address_(std::move(address)), state_{std::move(joint_names), std::move(measured), 0.004} {}

  const std::string& address() const override { return address_; }
  absl::StatusOr<planner::BoxState> WaitForRest(absl::Duration /*timeout*/,
                                                double /*tolerance*/) override {
    return state_;
  }
  absl::Status CheckStart(absl::Span<const double> /*requested*/,
                          const planner::BoxState& /*state*/) const override {
    return absl::OkStatus();
  }
  absl::StatusOr<planner::ExecutionSummary> Execute(const interpolation::Trajectory& trajectory,
                                                    double /*cycle_s*/,
                                                    const std::string& /*client_id*/,
                                                    const planner::ExecutionObserver&) override {
    MutexLock lock(&mu_);
    played_.push_back(trajectory);
    return planner::ExecutionSummary{static_cast<int64_t>(trajectory.points.size()), 0};
  }
  absl::StatusOr<planner::ExecutionSummary> Stream(const interpolation::Trajectory& trajectory,
                                                   double cycle_s, const std::string& client_id,
                                                   int /*lead_cycles*/,
                                                   const planner::ExecutionObserver& o) override {
    return Execute(trajectory, cycle_s, client_id, o);
  }
  std::vector<interpolation::Trajectory> played() const {
    MutexLock lock(&mu_);
    return played_;
  }

 private:
  const std::string address_;
  const planner::BoxState state_;
  mutable Mutex mu_;
  std::vector<interpolation::Trajectory> played_ ABSL_GUARDED_BY(mu_);
};

struct TestRobot {
  std::string name;
  std::shared_ptr<const model::RobotModel> model;
  std::vector<double> rest;  // where its box's arm is
  std::shared_ptr<RecordingBox> box;
  std::string model_hash;
};

TestRobot MakeRobot(std::string name, std::shared_ptr<const model::RobotModel> model,
                    std::vector<double> rest) {
  TestRobot r{.name = std::move(name),
              .model = std::move(model),
              .rest = std::move(rest),
              .box = nullptr,
              .model_hash = ""};
  r.box = std::make_shared<RecordingBox>("box-of-" + r.name, r.model->joint_names(), r.rest);
  r.model_hash = collision::CollisionModelHash(*r.model, 0.0,
                                               collision::ComputeAllowedCollisionMatrix(*r.model));
  return r;
}

// One planner service serving `robots` in this order, on 127.0.0.1:<free port>.
class RobotsServer {
 public:
  explicit RobotsServer(const std::vector<TestRobot>& robots) {
    registry_ = std::make_shared<prometheus::Registry>();
    auto metrics = std::make_shared<PlannerMetrics>(*registry_);
    std::vector<PlannerRobotOptions> all;
    for (const TestRobot& r : robots) {
      collision::FclOptions fcl;
      fcl.acm = collision::ComputeAllowedCollisionMatrix(*r.model);
      PlannerRobotOptions o;
      o.robot = r.model;
      o.robot_name = r.name;
      o.collision_model_hash = r.model_hash;
      o.checker_factory = MakeInProcessCheckerFactory(r.model, fcl, 4, metrics, r.name);
      o.metrics = metrics;
      o.machinebox = r.box;
      all.push_back(std::move(o));
    }
    PlannerServiceOptions options;
    static_cast<PlannerRobotOptions&>(options) = all[0];
    options.more_robots.assign(all.begin() + 1, all.end());
    VRC_CHECK(ValidatePlannerServiceOptions(options).ok());
    service_ = std::make_unique<PlannerServiceImpl>(std::move(options));
    grpc::ServerBuilder builder;
    int port = 0;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
    builder.RegisterService(service_.get());
    server_ = builder.BuildAndStart();
    VRC_CHECK(server_ != nullptr && port > 0);
    stub_ = v1::PlannerService::NewStub(grpc::CreateChannel("127.0.0.1:" + std::to_string(port),
                                                            grpc::InsecureChannelCredentials()));
  }
  ~RobotsServer() { server_->Shutdown(std::chrono::system_clock::now()); }

  grpc::Status Plan(const v1::PlanRequest& request, v1::PlanResponse* response) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    return stub_->Plan(&context, request, response);
  }
  v1::PlannerInfo Info() {
    grpc::ClientContext context;
    v1::PlannerInfo info;
    VRC_CHECK(stub_->GetPlannerInfo(&context, v1::GetPlannerInfoRequest(), &info).ok());
    return info;
  }
  // plans_total for this robot, type and result; 0 when absent.
  double Plans(const std::string& robot, const std::string& type, const std::string& result) {
    const prometheus::Labels want{{"robot", robot}, {"type", type}, {"result", result}};
    for (const prometheus::MetricFamily& f : registry_->Collect()) {
      if (f.name != "vrc_planner_plans_total") continue;
      for (const prometheus::ClientMetric& m : f.metric) {
        prometheus::Labels got;
        for (const auto& l : m.label) got[l.name] = l.value;
        if (got == want) return m.counter.value;
      }
    }
    return 0;
  }

 private:
  std::shared_ptr<prometheus::Registry> registry_;
  std::unique_ptr<PlannerServiceImpl> service_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<v1::PlannerService::Stub> stub_;
};

// A PTP move of `robot` from its rest turning the first joint by `dq0`, for `robot_name`.
planning::PlanRequest PtpFromRest(const TestRobot& robot, double dq0) {
  planning::PlanRequest r;
  r.type = planning::PlanningType::kPtp;
  r.q_start = Eigen::Map<const Eigen::VectorXd>(robot.rest.data(),
                                                static_cast<Eigen::Index>(robot.rest.size()));
  Eigen::VectorXd goal = r.q_start;
  goal[0] += dq0;
  r.q_goal = goal;
  return r;
}

v1::PlanRequest Wire(const TestRobot& robot, const planning::PlanRequest& r) {
  v1::PlanRequest wire;
  PlanRequestToProto(r, nullptr, robot.model_hash, robot.model->content_hash(), &wire);
  wire.set_robot_name(robot.name);
  return wire;
}

class PlannerRobotsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    setenv("VRC_DATA_DIR", VRC_BINARY_DIR "/share/vrc", 1);
    const scene::Scenario scenario = vrc::testing::PickPlaceScenario();
    std::vector<double> a(scenario.q_start.data(),
                          scenario.q_start.data() + scenario.q_start.size());
    // The bundled arm as every program loads it, and again with a longer TCP under another name.
    absl::StatusOr<cli::LoadedRobot> left = cli::LoadRobot(cli::RobotFlags());
    ASSERT_TRUE(left.ok()) << left.status();
    cli::RobotFlags right_flags;
    right_flags.tcp = "0,0,0.2,0,0,0";
    absl::StatusOr<cli::LoadedRobot> right = cli::LoadRobot(right_flags);
    ASSERT_TRUE(right.ok()) << right.status();
    robots_.push_back(MakeRobot("arm_left", left->robot, a));
    robots_.push_back(MakeRobot("arm_right", right->robot, a));
    if (vrc::testing::HavePanda()) {
      absl::StatusOr<model::RobotModel> panda = vrc::testing::LoadPanda(
          "panda_arm", {{"panda_finger_joint1", 0.035}, {"panda_finger_joint2", 0.035}});
      ASSERT_TRUE(panda.ok()) << panda.status();
      // Its SRDF's "ready" state.
      robots_.push_back(MakeRobot("panda",
                                  std::make_shared<const model::RobotModel>(*std::move(panda)),
                                  {0, -0.785, 0, -2.356, 0, 1.571, 0.785}));
    }
    server_ = std::make_unique<RobotsServer>(robots_);
  }

  // The plan of `robot` in this process, on a checker of its own model.
  planning::PlanResult Local(const TestRobot& robot, const planning::PlanRequest& r) {
    auto checker = collision::FclCollisionChecker::Create(*robot.model, scene::Scene{});
    VRC_CHECK(checker.ok());
    absl::StatusOr<planning::PlanResult> result = planning::Plan(*robot.model, **checker, r);
    VRC_CHECK(result.ok()) << result.status();
    return *std::move(result);
  }

  std::vector<TestRobot> robots_;
  std::unique_ptr<RobotsServer> server_;
};

TEST_F(PlannerRobotsTest, EachRobotPlansWithItsOwnModel) {
  for (const TestRobot& robot : robots_) {
    SCOPED_TRACE(robot.name);
    const planning::PlanRequest r = PtpFromRest(robot, 0.3);
    v1::PlanResponse response;
    grpc::Status s = server_->Plan(Wire(robot, r), &response);
    ASSERT_TRUE(s.ok()) << s.error_message();
    EXPECT_EQ(response.robot_hash(), robot.model->content_hash());
    EXPECT_EQ(response.model_hash(), robot.model_hash);
    EXPECT_EQ(response.robot_name(), robot.name);
    absl::StatusOr<planning::PlanResult> got = PlanResultFromProto(response);
    ASSERT_TRUE(got.ok()) << got.status();
    const planning::PlanResult local = Local(robot, r);
    ASSERT_EQ(got->trajectory.points.size(), local.trajectory.points.size());
    for (size_t k = 0; k < local.trajectory.points.size(); ++k) {
      ASSERT_EQ(got->trajectory.points[k].positions, local.trajectory.points[k].positions);
    }
    EXPECT_EQ(got->trajectory.points.front().positions.size(),
              static_cast<Eigen::Index>(robot.rest.size()));
    EXPECT_EQ(server_->Plans(robot.name, "ptp", "ok"), 1);
  }
  // The two arms share a collision model (the pods' concern) but not a TCP.
  EXPECT_EQ(robots_[0].model_hash, robots_[1].model_hash);
  EXPECT_NE(robots_[0].model->content_hash(), robots_[1].model->content_hash());
}

// Requests for different robots at once: each gets its own robot's plan, as one at a time.
TEST_F(PlannerRobotsTest, ConcurrentPlansForEveryRobotAreTheirPlansAlone) {
  constexpr int kPerRobot = 3;
  std::vector<std::thread> threads;
  std::vector<std::vector<v1::PlanResponse>> responses(robots_.size(),
                                                       std::vector<v1::PlanResponse>(kPerRobot));
  std::vector<std::vector<grpc::Status>> statuses(robots_.size(),
                                                  std::vector<grpc::Status>(kPerRobot));
  for (size_t i = 0; i < robots_.size(); ++i) {
    for (int k = 0; k < kPerRobot; ++k) {
      threads.emplace_back([&, i, k] {
        const TestRobot& robot = robots_[i];
        statuses[i][k] =
            server_->Plan(Wire(robot, PtpFromRest(robot, 0.1 * (k + 1))), &responses[i][k]);
      });
    }
  }
  for (std::thread& t : threads) t.join();
  for (size_t i = 0; i < robots_.size(); ++i) {
    const TestRobot& robot = robots_[i];
    for (int k = 0; k < kPerRobot; ++k) {
      SCOPED_TRACE(robot.name + " #" + std::to_string(k));
      ASSERT_TRUE(statuses[i][k].ok()) << statuses[i][k].error_message();
      EXPECT_EQ(responses[i][k].robot_name(), robot.name);
      absl::StatusOr<planning::PlanResult> got = PlanResultFromProto(responses[i][k]);
      ASSERT_TRUE(got.ok()) << got.status();
      const planning::PlanResult local = Local(robot, PtpFromRest(robot, 0.1 * (k + 1)));
      ASSERT_EQ(got->trajectory.points.size(), local.trajectory.points.size());
      EXPECT_EQ(got->trajectory.points.back().positions, local.trajectory.points.back().positions);
    }
    EXPECT_EQ(server_->Plans(robot.name, "ptp", "ok"), kPerRobot);
  }
}

TEST_F(PlannerRobotsTest, ARequestWithAnotherRobotsJointCountIsInvalidArgument) {
  if (robots_.size() < 3) GTEST_SKIP() << "no Panda at " << vrc::testing::PandaUrdfPath();
  const TestRobot& arm = robots_[0];
  const TestRobot& panda = robots_[2];
  // The arm's 6-joint request sent to the Panda (7 joints), without hashes: refused by its size.
  v1::PlanRequest wire;
  PlanRequestToProto(PtpFromRest(arm, 0.3), nullptr, "", "", &wire);
  wire.set_robot_name(panda.name);
  v1::PlanResponse response;
  grpc::Status s = server_->Plan(wire, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
  EXPECT_THAT(s.error_message(), HasSubstr("6"));
  EXPECT_EQ(server_->Plans(panda.name, "unknown", "invalid_argument"), 1);
  EXPECT_EQ(server_->Plans(arm.name, "unknown", "invalid_argument"), 0);
}

TEST_F(PlannerRobotsTest, AnEmptyOrUnknownRobotNameIsRefusedListingTheRobots) {
  v1::PlanRequest wire = Wire(robots_[0], PtpFromRest(robots_[0], 0.3));
  v1::PlanResponse response;
  wire.set_robot_name("");
  grpc::Status s = server_->Plan(wire, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
  EXPECT_THAT(s.error_message(), HasSubstr("robot_name is empty and the planner serves"));
  EXPECT_THAT(s.error_message(), HasSubstr("arm_left, arm_right"));
  wire.set_robot_name("arm_middle");
  s = server_->Plan(wire, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND) << s.error_message();
  EXPECT_THAT(s.error_message(),
              HasSubstr("robot_name 'arm_middle' is not a robot of this planner; it serves "
                        "arm_left, arm_right"));
  for (const TestRobot& robot : robots_) EXPECT_TRUE(robot.box->played().empty());
}

TEST_F(PlannerRobotsTest, ExecutionGoesOnlyToTheNamedRobotsBox) {
  const TestRobot& left = robots_[0];
  const TestRobot& right = robots_[1];
  v1::PlanRequest wire = Wire(right, PtpFromRest(right, -0.4));
  wire.clear_start();  // from where the arm is
  wire.set_execute(v1::EXECUTE_MODE_AFTER_PLANNING);
  v1::PlanResponse response;
  grpc::Status s = server_->Plan(wire, &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(response.execution().machinebox(), "box-of-arm_right");
  ASSERT_EQ(right.box->played().size(), 1u);
  EXPECT_TRUE(left.box->played().empty());
  EXPECT_EQ(right.box->played()[0].joint_names, right.model->joint_names());

  // A plan made for the right arm (its robot hash: its model and TCP) is not executable on the
  // left one: refused before anything moves.
  wire.set_robot_name(left.name);
  s = server_->Plan(wire, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << s.error_message();
  EXPECT_THAT(s.error_message(), HasSubstr("does not match the planner's robot"));
  EXPECT_THAT(s.error_message(), HasSubstr("(robot arm_left)"));
  EXPECT_TRUE(left.box->played().empty());
  EXPECT_EQ(right.box->played().size(), 1u);
}

TEST_F(PlannerRobotsTest, GetPlannerInfoListsEveryRobotAndKeepsTheFirstInTheSingleFields) {
  const v1::PlannerInfo info = server_->Info();
  ASSERT_EQ(info.robots_size(), static_cast<int>(robots_.size()));
  for (size_t i = 0; i < robots_.size(); ++i) {
    const v1::RobotInfo& r = info.robots(static_cast<int>(i));
    EXPECT_EQ(r.name(), robots_[i].name);
    EXPECT_EQ(r.joints_size(), static_cast<int>(robots_[i].rest.size()));
    EXPECT_EQ(r.model_hash(), robots_[i].model_hash);
    EXPECT_EQ(r.robot_hash(), robots_[i].model->content_hash());
    EXPECT_EQ(r.machinebox(), "box-of-" + robots_[i].name);
    absl::StatusOr<Eigen::Isometry3d> tcp = PoseFromProto(r.tcp(), "tcp");
    ASSERT_TRUE(tcp.ok()) << tcp.status();
    EXPECT_TRUE(tcp->isApprox(robots_[i].model->X_TipE()));
  }
  EXPECT_EQ(info.robots(0).tip_link(), "tool");
  EXPECT_EQ(info.robots(1).tcp().position_m().z(), 0.2);
  EXPECT_EQ(info.robot_name(), "arm_left");
  EXPECT_EQ(info.robot_hash(), robots_[0].model->content_hash());
  EXPECT_EQ(info.model_hash(), robots_[0].model_hash);
  EXPECT_EQ(info.machinebox(), "box-of-arm_left");
  EXPECT_EQ(info.joints_size(), 6);
}

TEST(PlannerRobotsOptionsTest, ANameGivenTwiceIsInvalidArgument) {
  auto robot = std::make_shared<const model::RobotModel>(vrc::testing::TwoLinkArm());
  PlannerServiceOptions options;
  options.robot = robot;
  options.robot_name = "twin";
  PlannerRobotOptions other;
  other.robot = robot;
  options.more_robots.push_back(other);
  EXPECT_TRUE(ValidatePlannerServiceOptions(options).ok());  // "twin" and the model's name
  options.more_robots.back().robot_name = "twin";
  EXPECT_EQ(ValidatePlannerServiceOptions(options),
            absl::InvalidArgumentError("robot name 'twin' is given to robots 1 and 2"));
}

}  // namespace
}  // namespace vrc::rpc
