// The planner service over a real in-process gRPC server (loopback, port 0), compared bit for bit
// with planning::Plan in-process, plus the PlanRequest / PlanResponse conversion.
#include "internal/planner_service/planner_service.h"

#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "internal/cli/plan_command.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/collision/fcl_checker.h"
#include "internal/common/check.h"
#include "internal/planner_service/plan_convert.h"
#include "internal/rpc/convert.h"
#include "internal/scene/scenario.h"
#include "internal/testing/test_robots.h"
#include "prometheus/registry.h"

namespace vrc::rpc {
namespace {

using ::testing::HasSubstr;
using Clock = std::chrono::steady_clock;

// ------------------------------------------------------------------------------------------------
// Conversion

v1::PlanRequest MinimalRequest(int n) {
  v1::PlanRequest r;
  r.set_type(v1::PLANNING_TYPE_PTP);
  for (int i = 0; i < n; ++i) {
    r.mutable_start()->add_values(0.1 * i);
    r.mutable_goal_joints()->add_values(-0.1 * i);
  }
  return r;
}

TEST(PlanConvertTest, ZeroFieldsTakeThePlannersDefaultsWhichAreTheCliFlagsDefaults) {
  v1::PlanRequest in = MinimalRequest(3);
  in.mutable_constraint();  // set, every field zero
  absl::StatusOr<DecodedPlanRequest> d = PlanRequestFromProto(in, 3);
  ASSERT_TRUE(d.ok()) << d.status();
  const planning::PlanRequest& r = d->request;
  const planning::PlanRequest defaults;
  const cli::PlannerFlags flags;
  EXPECT_EQ(r.seed, defaults.seed);
  EXPECT_EQ(flags.seed, defaults.seed);
  EXPECT_EQ(r.rrt.step, defaults.rrt.step);
  EXPECT_EQ(flags.step, defaults.rrt.step);
  EXPECT_EQ(r.rrt.goal_distance_m, defaults.rrt.goal_distance_m);
  EXPECT_EQ(flags.goal_distance_m, defaults.rrt.goal_distance_m);
  EXPECT_EQ(r.rrt.max_iterations, defaults.rrt.max_iterations);
  EXPECT_EQ(flags.max_iterations, defaults.rrt.max_iterations);
  EXPECT_EQ(r.rrt.max_iterations, 150000);
  EXPECT_EQ(r.rrt.max_candidates, defaults.rrt.max_candidates);
  EXPECT_EQ(flags.max_candidates, defaults.rrt.max_candidates);
  EXPECT_EQ(r.rrt.expansion, planning::ExpansionSet::kAllCombinations);
  EXPECT_EQ(defaults.rrt.expansion, planning::ExpansionSet::kAllCombinations);
  EXPECT_EQ(flags.expansion, "all");
  EXPECT_TRUE(r.rrt.check_edges);
  EXPECT_TRUE(r.rrt.memoize_verdicts);
  EXPECT_TRUE(defaults.rrt.memoize_verdicts);
  EXPECT_TRUE(flags.verdict_memo);
  EXPECT_EQ(r.shortcut_iterations, defaults.shortcut_iterations);
  EXPECT_EQ(flags.shortcut_iterations, defaults.shortcut_iterations);
  EXPECT_EQ(r.timing.velocity_scaling, defaults.timing.velocity_scaling);
  EXPECT_EQ(flags.velocity_scaling, defaults.timing.velocity_scaling);
  EXPECT_EQ(r.timing.acceleration_scaling, defaults.timing.acceleration_scaling);
  EXPECT_EQ(flags.acceleration_scaling, defaults.timing.acceleration_scaling);
  EXPECT_EQ(r.timing.cycle_s, defaults.timing.cycle_s);
  EXPECT_EQ(flags.cycle_ms / 1000.0, defaults.timing.cycle_s);
  EXPECT_EQ(r.check_resolution, defaults.check_resolution);
  ASSERT_TRUE(r.constraint.has_value());
  EXPECT_EQ(r.constraint->tool_axis_E, Eigen::Vector3d::UnitZ());
  EXPECT_EQ(r.constraint->tolerance_rad, planning::HorizontalConstraint{}.tolerance_rad);
  EXPECT_FALSE(d->scene.has_value());
  EXPECT_TRUE(d->model_hash.empty());
  EXPECT_EQ(r.connect.max_iterations, defaults.connect.max_iterations);
  EXPECT_EQ(flags.connect_iterations, defaults.connect.max_iterations);
  EXPECT_EQ(r.connect.range, defaults.connect.range);
  EXPECT_EQ(flags.range, defaults.connect.range);
}

// No type: CONNECT, on the wire (UNSPECIFIED), in planning::PlanRequest and on the command line.
TEST(PlanConvertTest, NoTypeIsConnect) {
  v1::PlanRequest in = MinimalRequest(3);
  in.set_type(v1::PLANNING_TYPE_UNSPECIFIED);
  absl::StatusOr<DecodedPlanRequest> d = PlanRequestFromProto(in, 3);
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->request.type, planning::PlanningType::kConnect);
  EXPECT_EQ(planning::PlanRequest().type, planning::PlanningType::kConnect);
  EXPECT_EQ(*planning::ParsePlanningType(cli::PlannerFlags().type),
            planning::PlanningType::kConnect);
  planning::PlanRequest r;
  r.q_start = Eigen::Vector3d::Zero();
  r.q_goal = Eigen::Vector3d::Ones();
  r.connect.max_iterations = 321;
  r.connect.range = 0.75;
  v1::PlanRequest wire;
  PlanRequestToProto(r, nullptr, "", "", &wire);
  EXPECT_EQ(wire.type(), v1::PLANNING_TYPE_CONNECT);
  d = PlanRequestFromProto(wire, 3);
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->request.type, planning::PlanningType::kConnect);
  EXPECT_EQ(d->request.connect.max_iterations, 321);
  EXPECT_EQ(d->request.connect.range, 0.75);
  r.connect.max_iterations = 0;
  EXPECT_THAT(CheckRequestRepresentable(r).message(), HasSubstr("CONNECT iteration bound of 0"));
}

TEST(PlanConvertTest, RoundTripIsExact) {
  planning::PlanRequest r;
  r.type = planning::PlanningType::kCirc;
  r.q_start = Eigen::Vector3d(0.1, -0.2, 1.0 / 3.0);
  r.X_WE_goal = Eigen::Isometry3d::Identity();
  r.X_WE_goal->linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).matrix();
  r.X_WE_goal->translation() = Eigen::Vector3d(0.3, 1.0 / 7.0, -0.2);
  r.p_W_via = Eigen::Vector3d(0.25, 0.1, M_PI / 10);
  r.constraint = planning::HorizontalConstraint{Eigen::Vector3d(0, 0.6, 0.8), 0.123};
  r.seed = 77;
  r.timing.velocity_scaling = 0.3;
  r.timing.acceleration_scaling = 0.7;
  r.timing.cycle_s = 0.004;
  r.rrt.step = 0.02;
  r.rrt.goal_distance_m = 0.01;
  r.rrt.max_iterations = 1234;
  r.rrt.expansion = planning::ExpansionSet::kSingleJoint;
  r.rrt.max_candidates = 9;
  r.rrt.check_edges = false;
  r.rrt.memoize_verdicts = false;
  r.shortcut_iterations = 0;  // none
  ASSERT_TRUE(CheckRequestRepresentable(r).ok());
  scene::Scene scene;
  scene.objects.push_back(scene::Object{
      "post", geometry::Geometry{geometry::Cylinder{0.05, 0.4},
                                 Eigen::Isometry3d(Eigen::Translation3d(0.4, 0, 0.2))}});
  v1::PlanRequest wire;
  PlanRequestToProto(r, &scene, "abc", "def", &wire);
  absl::StatusOr<DecodedPlanRequest> d = PlanRequestFromProto(wire, 3);
  ASSERT_TRUE(d.ok()) << d.status();
  const planning::PlanRequest& o = d->request;
  EXPECT_EQ(o.type, r.type);
  EXPECT_EQ(o.q_start, r.q_start);
  EXPECT_FALSE(o.q_goal.has_value());
  ASSERT_TRUE(o.X_WE_goal.has_value());
  EXPECT_EQ(o.X_WE_goal->matrix(), r.X_WE_goal->matrix()) << "bit for bit";
  EXPECT_EQ(*o.p_W_via, *r.p_W_via);
  EXPECT_EQ(o.constraint->tool_axis_E, r.constraint->tool_axis_E);
  EXPECT_EQ(o.constraint->tolerance_rad, r.constraint->tolerance_rad);
  EXPECT_EQ(o.seed, 77u);
  EXPECT_EQ(o.timing.velocity_scaling, 0.3);
  EXPECT_EQ(o.timing.acceleration_scaling, 0.7);
  EXPECT_EQ(o.timing.cycle_s, 0.004);
  EXPECT_EQ(o.rrt.step, 0.02);
  EXPECT_EQ(o.rrt.goal_distance_m, 0.01);
  EXPECT_EQ(o.rrt.max_iterations, 1234);
  EXPECT_EQ(o.rrt.expansion, planning::ExpansionSet::kSingleJoint);
  EXPECT_EQ(o.rrt.max_candidates, 9);
  EXPECT_FALSE(o.rrt.check_edges);
  EXPECT_FALSE(o.rrt.memoize_verdicts);
  EXPECT_EQ(o.shortcut_iterations, 0);
  ASSERT_TRUE(d->scene.has_value());
  EXPECT_EQ(scene::SceneHash(*d->scene), scene::SceneHash(scene));
  EXPECT_EQ(d->model_hash, "abc");
  EXPECT_EQ(d->robot_hash, "def");

  // An empty scene is sent as a scene (no obstacles), not as "the planner's default".
  scene::Scene empty;
  PlanRequestToProto(r, &empty, "", "", &wire);
  EXPECT_TRUE(wire.has_scene());
  PlanRequestToProto(r, nullptr, "", "", &wire);
  EXPECT_FALSE(wire.has_scene());
}

absl::Status Decode(const v1::PlanRequest& in) { return PlanRequestFromProto(in, 3).status(); }

TEST(PlanConvertTest, BadFieldsAreNamed) {
  v1::PlanRequest r = MinimalRequest(3);
  r.set_type(static_cast<v1::PlanningType>(42));
  EXPECT_EQ(Decode(r).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Decode(r).message(),
              HasSubstr("type: unknown planning type 42 (set PTP, LIN, CIRC, RRT or CONNECT)"));
  r = MinimalRequest(3);
  r.mutable_connect()->set_max_iterations(-3);
  EXPECT_EQ(Decode(r).message(), "connect.max_iterations must be > 0, got -3");
  r = MinimalRequest(3);
  r.mutable_connect()->set_range(-0.5);
  EXPECT_EQ(Decode(r).message(), "connect.range must be > 0, got -0.5");

  r = MinimalRequest(3);
  r.mutable_start()->set_values(2, std::nan(""));
  EXPECT_EQ(Decode(r).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Decode(r).message(), "start.values[2] is NaN");
  r = MinimalRequest(3);
  r.mutable_goal_joints()->add_values(1);
  EXPECT_EQ(Decode(r).message(), "goal_joints.values has 4 joint values, the robot has 3");
  r = MinimalRequest(3);
  r.clear_goal_joints();
  EXPECT_THAT(Decode(r).message(), HasSubstr("goal: not set"));
  r = MinimalRequest(3);
  r.mutable_goal_pose()->mutable_position_m()->set_y(INFINITY);
  EXPECT_EQ(Decode(r).message(), "goal_pose.position_m.y is infinite");
  r = MinimalRequest(3);
  r.set_type(v1::PLANNING_TYPE_CIRC);
  EXPECT_EQ(Decode(r).message(), "via_position_m: CIRC needs a via point");
  r = MinimalRequest(3);
  r.mutable_rrt()->set_step(-1);
  EXPECT_EQ(Decode(r).message(), "rrt.step must be > 0, got -1");
  r = MinimalRequest(3);
  r.mutable_rrt()->set_max_iterations(-5);
  EXPECT_THAT(Decode(r).message(), HasSubstr("rrt.max_iterations"));
  r = MinimalRequest(3);
  r.mutable_rrt()->set_expansion(static_cast<v1::ExpansionSet>(9));
  EXPECT_THAT(Decode(r).message(), HasSubstr("rrt.expansion"));
  r = MinimalRequest(3);
  r.set_velocity_scaling(2);
  EXPECT_EQ(Decode(r).message(), "velocity_scaling = 2 must be in (0, 1]");
  r = MinimalRequest(3);
  r.set_cycle_s(std::nan(""));
  EXPECT_EQ(Decode(r).message(), "cycle_s is NaN");
  r = MinimalRequest(3);
  r.mutable_constraint()->set_tolerance_rad(-0.1);
  EXPECT_THAT(Decode(r).message(), HasSubstr("constraint.tolerance_rad must be > 0"));
  r = MinimalRequest(3);
  r.mutable_scene()->add_objects()->set_name("wall");
  EXPECT_THAT(Decode(r).message(), HasSubstr("scene.objects[0] ('wall') has no shape"));
}

TEST(PlanConvertTest, ValuesTheProtocolReadsAsDefaultsAreRefusedOnTheClient) {
  planning::PlanRequest r;
  r.seed = 0;
  EXPECT_THAT(CheckRequestRepresentable(r).message(), HasSubstr("seed 0"));
  r = planning::PlanRequest{};
  r.type = planning::PlanningType::kRrt;
  r.rrt.step = 0;
  EXPECT_THAT(CheckRequestRepresentable(r).message(), HasSubstr("RRT step 0"));
  r.type = planning::PlanningType::kPtp;
  EXPECT_TRUE(CheckRequestRepresentable(r).ok()) << "the RRT step does not matter for PTP";
  r = planning::PlanRequest{};
  r.check_resolution = 0.02;
  EXPECT_THAT(CheckRequestRepresentable(r).message(), HasSubstr("check resolution"));
  r = planning::PlanRequest{};
  r.shortcut_iterations = 0;
  EXPECT_TRUE(CheckRequestRepresentable(r).ok());
}

// ------------------------------------------------------------------------------------------------
// The service on a real server

// Exact equality of everything a client sees of a plan.
void ExpectSamePlan(const planning::PlanResult& local, const v1::PlanResponse& remote) {
  absl::StatusOr<planning::PlanResult> got = PlanResultFromProto(remote);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->stats.tree_size, local.stats.tree_size);
  EXPECT_EQ(got->stats.iterations, local.stats.iterations);
  EXPECT_EQ(got->stats.cd_queries, local.stats.cd_queries);
  EXPECT_EQ(got->stats.rrt_cd_queries, local.stats.rrt_cd_queries);
  EXPECT_EQ(got->stats.checker_calls, local.stats.checker_calls);
  EXPECT_EQ(got->stats.raw_path_waypoints, local.stats.raw_path_waypoints);
  EXPECT_EQ(got->stats.waypoints, local.stats.waypoints);
  EXPECT_EQ(got->q_goal, local.q_goal);
  ASSERT_EQ(got->waypoints.size(), local.waypoints.size());
  for (size_t k = 0; k < local.waypoints.size(); ++k) {
    EXPECT_EQ(got->waypoints[k], local.waypoints[k]);
  }
  EXPECT_EQ(got->trajectory.joint_names, local.trajectory.joint_names);
  ASSERT_EQ(got->trajectory.points.size(), local.trajectory.points.size());
  for (size_t k = 0; k < local.trajectory.points.size(); ++k) {
    const auto& a = got->trajectory.points[k];
    const auto& b = local.trajectory.points[k];
    ASSERT_EQ(a.time_from_start_s, b.time_from_start_s) << "point " << k;
    ASSERT_EQ(a.positions, b.positions) << "point " << k;
    ASSERT_EQ(a.velocities, b.velocities) << "point " << k;
    if (b.accelerations.size() > 0) {
      ASSERT_EQ(a.accelerations, b.accelerations) << "point " << k;
    }
  }
  EXPECT_EQ(remote.stats().remote_calls(), 0u);
}

// A planner service for one robot and default scene, on 127.0.0.1:<free port>.
class PlannerServer {
 public:
  PlannerServer(std::shared_ptr<const model::RobotModel> robot, scene::Scene default_scene,
                int progress_every = 1000)
      : robot_(std::move(robot)) {
    registry_ = std::make_shared<prometheus::Registry>();
    metrics_ = std::make_shared<PlannerMetrics>(*registry_);
    collision::FclOptions fcl;
    fcl.acm = collision::ComputeAllowedCollisionMatrix(*robot_);
    PlannerServiceOptions options;
    options.robot = robot_;
    options.collision_model_hash = collision::CollisionModelHash(*robot_, 0.0, *fcl.acm);
    options.default_scene = std::move(default_scene);
    options.checker_factory = MakeInProcessCheckerFactory(robot_, fcl, 4, metrics_);
    options.progress_every = progress_every;
    options.metrics = metrics_;
    model_hash_ = options.collision_model_hash;
    service_ = std::make_unique<PlannerServiceImpl>(std::move(options));
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port_);
    builder.RegisterService(service_.get());
    server_ = builder.BuildAndStart();
    VRC_CHECK(server_ != nullptr && port_ > 0);
    stub_ = v1::PlannerService::NewStub(grpc::CreateChannel("127.0.0.1:" + std::to_string(port_),
                                                            grpc::InsecureChannelCredentials()));
  }
  ~PlannerServer() { server_->Shutdown(std::chrono::system_clock::now()); }

  v1::PlannerService::Stub& stub() { return *stub_; }
  const std::string& model_hash() const { return model_hash_; }

  // The sum of a counter over the series in the registry that carry these labels (among others:
  // every series also names its robot); 0 when absent.
  double Counter(const std::string& name, const prometheus::Labels& labels) const {
    double sum = 0;
    for (const prometheus::MetricFamily& f : registry_->Collect()) {
      if (f.name != name) continue;
      for (const prometheus::ClientMetric& m : f.metric) {
        prometheus::Labels got;
        for (const auto& l : m.label) got[l.name] = l.value;
        if (std::includes(got.begin(), got.end(), labels.begin(), labels.end())) {
          sum += m.counter.value;
        }
      }
    }
    return sum;
  }
  double Gauge(const std::string& name) const {
    for (const prometheus::MetricFamily& f : registry_->Collect()) {
      if (f.name == name && !f.metric.empty()) return f.metric[0].gauge.value;
    }
    return -1;
  }

 private:
  std::shared_ptr<const model::RobotModel> robot_;
  std::shared_ptr<prometheus::Registry> registry_;
  std::shared_ptr<PlannerMetrics> metrics_;
  std::string model_hash_;
  std::unique_ptr<PlannerServiceImpl> service_;
  int port_ = 0;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<v1::PlannerService::Stub> stub_;
};

grpc::Status CallPlan(v1::PlannerService::Stub& stub, const v1::PlanRequest& request,
                      v1::PlanResponse* response, double timeout_s = 60) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() +
                       std::chrono::microseconds(static_cast<int64_t>(timeout_s * 1e6)));
  return stub.Plan(&context, request, response);
}

// The two-link arm of rrt_test: a pillar in front, the straight move from one side to the other
// hits it.
class TwoJointPlanner : public ::testing::Test {
 protected:
  void SetUp() override {
    robot_ = std::make_shared<const model::RobotModel>(vrc::testing::TwoLinkArm());
    scene_ = vrc::testing::PillarInFront();
    server_ = std::make_unique<PlannerServer>(robot_, scene::Scene{}, /*progress_every=*/5);
  }

  planning::PlanRequest Request(planning::PlanningType type, uint64_t seed = 3) const {
    planning::PlanRequest r;
    r.type = type;
    r.q_start = Eigen::Vector2d(-0.8, 0.3);
    r.q_goal = Eigen::Vector2d(0.8, -0.3);
    r.seed = seed;
    return r;
  }
  v1::PlanRequest Wire(const planning::PlanRequest& r, const scene::Scene* scene) const {
    v1::PlanRequest wire;
    PlanRequestToProto(r, scene, server_->model_hash(), robot_->content_hash(), &wire);
    return wire;
  }
  absl::StatusOr<planning::PlanResult> Local(const planning::PlanRequest& r,
                                             const scene::Scene& scene) const {
    auto checker = collision::FclCollisionChecker::Create(*robot_, scene);
    VRC_CHECK(checker.ok());
    return planning::Plan(*robot_, **checker, r);
  }

  std::shared_ptr<const model::RobotModel> robot_;
  scene::Scene scene_;
  std::unique_ptr<PlannerServer> server_;
};

TEST_F(TwoJointPlanner, PtpWithoutObstaclesIsThePlanOfThisProcess) {
  const planning::PlanRequest r = Request(planning::PlanningType::kPtp);
  const scene::Scene none;
  absl::StatusOr<planning::PlanResult> local = Local(r, none);
  ASSERT_TRUE(local.ok()) << local.status();
  v1::PlanResponse response;
  grpc::Status s = CallPlan(server_->stub(), Wire(r, &none), &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  ExpectSamePlan(*local, response);
  EXPECT_EQ(response.model_hash(), server_->model_hash());
  EXPECT_EQ(response.scene_hash(), scene::SceneHash(none));
  EXPECT_EQ(response.robot_hash(), robot_->content_hash());
  EXPECT_EQ(response.collision(), "none");
  EXPECT_EQ(response.seed(), 3u);
  EXPECT_EQ(server_->Counter("vrc_planner_plans_total", {{"type", "ptp"}, {"result", "ok"}}), 1);
}

TEST_F(TwoJointPlanner, RrtAroundThePillarIsThePlanOfThisProcess) {
  const planning::PlanRequest r = Request(planning::PlanningType::kRrt);
  absl::StatusOr<planning::PlanResult> local = Local(r, scene_);
  ASSERT_TRUE(local.ok()) << local.status();
  ASSERT_GT(local->stats.tree_size, 10) << "the pillar makes it search";
  v1::PlanResponse response;
  grpc::Status s = CallPlan(server_->stub(), Wire(r, &scene_), &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  ExpectSamePlan(*local, response);
  EXPECT_EQ(response.scene_hash(), scene::SceneHash(scene_));

  // Without the verdict memo: the same tree and path, every repeat asked again.
  planning::PlanRequest no_memo = r;
  no_memo.rrt.memoize_verdicts = false;
  absl::StatusOr<planning::PlanResult> local_no_memo = Local(no_memo, scene_);
  ASSERT_TRUE(local_no_memo.ok()) << local_no_memo.status();
  s = CallPlan(server_->stub(), Wire(no_memo, &scene_), &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  ExpectSamePlan(*local_no_memo, response);
  EXPECT_EQ(response.stats().tree_size(), local->stats.tree_size);
  EXPECT_GE(response.stats().rrt_cd_queries(), local->stats.rrt_cd_queries);
}

TEST_F(TwoJointPlanner, ConcurrentPlansGiveTheSameResultAsOneAtATime) {
  const planning::PlanRequest r = Request(planning::PlanningType::kRrt, 5);
  absl::StatusOr<planning::PlanResult> local = Local(r, scene_);
  ASSERT_TRUE(local.ok()) << local.status();
  const v1::PlanRequest wire = Wire(r, &scene_);
  constexpr int kThreads = 4;
  std::vector<v1::PlanResponse> responses(kThreads);
  std::vector<grpc::Status> statuses(kThreads);
  std::vector<std::thread> threads;
  for (int i = 0; i < kThreads; ++i) {
    threads.emplace_back([&, i] { statuses[i] = CallPlan(server_->stub(), wire, &responses[i]); });
  }
  for (std::thread& t : threads) t.join();
  for (int i = 0; i < kThreads; ++i) {
    ASSERT_TRUE(statuses[i].ok()) << statuses[i].error_message();
    ExpectSamePlan(*local, responses[i]);
  }
  // One scene: its checker was built at most once per concurrent first use, then cloned.
  EXPECT_GE(server_->Counter("vrc_planner_scene_checkers_built_total", {}), 1);
  EXPECT_LE(server_->Counter("vrc_planner_scene_checkers_built_total", {}), kThreads);
  EXPECT_EQ(server_->Gauge("vrc_planner_plans_in_flight"), 0);
}

TEST_F(TwoJointPlanner, PlanStreamSendsProgressThenTheResult) {
  const planning::PlanRequest r = Request(planning::PlanningType::kRrt);
  absl::StatusOr<planning::PlanResult> local = Local(r, scene_);
  ASSERT_TRUE(local.ok()) << local.status();
  ASSERT_GE(local->stats.iterations, 10) << "enough iterations for progress every 5";
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  auto reader = server_->stub().PlanStream(&context, Wire(r, &scene_));
  v1::PlanEvent event;
  std::vector<v1::PlanProgress> progress;
  std::vector<v1::PlanResponse> results;
  while (reader->Read(&event)) {
    if (event.has_progress()) {
      EXPECT_TRUE(results.empty()) << "progress after the result";
      progress.push_back(event.progress());
    } else {
      ASSERT_TRUE(event.has_result());
      results.push_back(event.result());
    }
  }
  const grpc::Status s = reader->Finish();
  ASSERT_TRUE(s.ok()) << s.error_message();
  ASSERT_EQ(results.size(), 1u);
  ExpectSamePlan(*local, results[0]);
  ASSERT_EQ(static_cast<int>(progress.size()), local->stats.iterations / 5);
  for (size_t k = 0; k < progress.size(); ++k) {
    EXPECT_EQ(progress[k].iteration(), static_cast<int>(5 * (k + 1)));
    EXPECT_GE(progress[k].tree_size(), 1);
    EXPECT_GT(progress[k].cd_queries(), 0u);
    if (k > 0) {
      EXPECT_GE(progress[k].elapsed_s(), progress[k - 1].elapsed_s());
    }
  }
  EXPECT_LE(progress.back().cd_queries(), local->stats.rrt_cd_queries);
}

TEST_F(TwoJointPlanner, PlanStreamEndsWithTheErrorStatus) {
  planning::PlanRequest r = Request(planning::PlanningType::kRrt);
  r.q_start = Eigen::Vector2d(0, 0);  // link_2 runs through the pillar
  grpc::ClientContext context;
  auto reader = server_->stub().PlanStream(&context, Wire(r, &scene_));
  v1::PlanEvent event;
  EXPECT_FALSE(reader->Read(&event));
  const grpc::Status s = reader->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("start in collision: link_2 vs pillar"));
}

TEST_F(TwoJointPlanner, ExecutionWithoutAMachineBoxIsFailedPrecondition) {
  for (v1::ExecuteMode mode : {v1::EXECUTE_MODE_AFTER_PLANNING, v1::EXECUTE_MODE_STREAM}) {
    v1::PlanRequest wire = Wire(Request(planning::PlanningType::kPtp), nullptr);
    wire.set_execute(mode);
    v1::PlanResponse response;
    const grpc::Status s = CallPlan(server_->stub(), wire, &response);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << v1::ExecuteMode_Name(mode);
    EXPECT_THAT(s.error_message(), HasSubstr("execute " + v1::ExecuteMode_Name(mode) +
                                             ": the planner has no machine box"));
    EXPECT_FALSE(response.has_execution());
  }
}

TEST_F(TwoJointPlanner, WithoutASceneTheDefaultSceneIsUsed) {
  PlannerServer with_pillar(robot_, scene_);
  planning::PlanRequest r = Request(planning::PlanningType::kPtp);
  v1::PlanRequest wire;
  PlanRequestToProto(r, nullptr, "", "", &wire);
  v1::PlanResponse response;
  grpc::Status s = CallPlan(with_pillar.stub(), wire, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << s.error_message();
  EXPECT_THAT(s.error_message(), HasSubstr("vs pillar"));
  // The same request with an explicitly empty scene moves straight through.
  const scene::Scene none;
  PlanRequestToProto(r, &none, "", "", &wire);
  s = CallPlan(with_pillar.stub(), wire, &response);
  EXPECT_TRUE(s.ok()) << s.error_message();
}

TEST_F(TwoJointPlanner, BadInputsAreInvalidArgumentNamingTheField) {
  const scene::Scene none;
  v1::PlanRequest wire = Wire(Request(planning::PlanningType::kPtp), &none);
  v1::PlanResponse response;

  v1::PlanRequest bad = wire;
  bad.mutable_start()->set_values(1, std::nan(""));
  grpc::Status s = CallPlan(server_->stub(), bad, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(s.error_message(), "start.values[1] is NaN");

  bad = wire;
  bad.mutable_start()->add_values(0);
  s = CallPlan(server_->stub(), bad, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(s.error_message(), "start.values has 3 joint values, the robot has 2");

  bad = wire;
  bad.mutable_connect()->set_max_iterations(-1);
  s = CallPlan(server_->stub(), bad, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(s.error_message(), "connect.max_iterations must be > 0, got -1");

  bad = wire;
  bad.set_type(static_cast<v1::PlanningType>(17));
  s = CallPlan(server_->stub(), bad, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("type: unknown planning type 17"));

  bad = wire;
  bad.mutable_goal_joints()->set_values(0, 3.5);  // limits [-3, 3]
  s = CallPlan(server_->stub(), bad, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("goal: joint 'j1' = 3.5 outside"));

  bad = wire;
  bad.set_model_hash("0123abcd");
  s = CallPlan(server_->stub(), bad, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(s.error_message(), HasSubstr("model_hash 0123abcd does not match"));

  bad = wire;
  bad.set_robot_hash("4567");
  s = CallPlan(server_->stub(), bad, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(s.error_message(), HasSubstr("robot_hash 4567 does not match the planner's robot"));

  EXPECT_EQ(server_->Counter("vrc_planner_plans_total",
                             {{"type", "unknown"}, {"result", "invalid_argument"}}),
            4);
  EXPECT_EQ(server_->Counter("vrc_planner_plans_total",
                             {{"type", "unknown"}, {"result", "failed_precondition"}}),
            2);
  EXPECT_EQ(server_->Counter("vrc_planner_plans_total",
                             {{"type", "ptp"}, {"result", "invalid_argument"}}),
            1);
  // Still serving.
  s = CallPlan(server_->stub(), wire, &response);
  EXPECT_TRUE(s.ok()) << s.error_message();
}

TEST_F(TwoJointPlanner, PastDeadlineIsDeadlineExceededPromptly) {
  const scene::Scene none;
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() - std::chrono::seconds(1));
  v1::PlanResponse response;
  const Clock::time_point start = Clock::now();
  grpc::Status s =
      server_->stub().Plan(&context, Wire(Request(planning::PlanningType::kRrt), &none), &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - start).count(), 0.5);
}

TEST_F(TwoJointPlanner, DeadlineDuringTheSearchStopsTheWork) {
  // Steps of 1e-4 rad towards a goal 1.6 rad away with Kmax 1e9: a search of many minutes.
  planning::PlanRequest r = Request(planning::PlanningType::kRrt);
  r.rrt.step = 1e-4;
  r.rrt.goal_distance_m = 1e-6;
  r.rrt.max_iterations = planning::kMaxRrtIterations;  // runs until stopped
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(300));
  v1::PlanResponse response;
  const Clock::time_point start = Clock::now();
  grpc::Status s = server_->stub().Plan(&context, Wire(r, &scene_), &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << s.error_message();
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - start).count(), 1.0);
  // The server gives up on its own within moments, not after Kmax: when its own deadline
  // passes, or a moment earlier when it sees the client go (the client's deadline fires first:
  // the server's is the sent timeout counted from when the call arrived, later under load).
  const auto stopped = [&] {
    return server_->Counter("vrc_planner_plans_total",
                            {{"type", "rrt"}, {"result", "deadline_exceeded"}}) +
           server_->Counter("vrc_planner_plans_total", {{"type", "rrt"}, {"result", "cancelled"}});
  };
  const Clock::time_point wait_until = Clock::now() + std::chrono::seconds(5);
  while (stopped() < 1 && Clock::now() < wait_until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(stopped(), 1);
  EXPECT_EQ(server_->Gauge("vrc_planner_plans_in_flight"), 0);
}

TEST_F(TwoJointPlanner, GetPlannerInfoNamesTheModel) {
  grpc::ClientContext context;
  v1::PlannerInfo info;
  grpc::Status s = server_->stub().GetPlannerInfo(&context, v1::GetPlannerInfoRequest(), &info);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(info.robot_name(), "planar2");
  ASSERT_EQ(info.joints_size(), 2);
  EXPECT_EQ(info.joints(0).name(), "j1");
  EXPECT_EQ(info.joints(0).lower(), -3);
  EXPECT_EQ(info.model_hash(), server_->model_hash());
  EXPECT_EQ(info.robot_hash(), robot_->content_hash());
  EXPECT_EQ(info.collision(), "none");
  EXPECT_EQ(info.collision_target(), "");
}

// The bundled Pick & Place cell: a PTP move from A turning the base, over the full 104k-triangle
// arm and the 12-box workspace.
TEST(PickPlacePlannerTest, PtpIsThePlanOfThisProcess) {
  auto scenario =
      scene::LoadScenarioFile(std::string(VRC_BINARY_DIR) + "/share/vrc/scenarios/pick-place.yaml");
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  model::LoadOptions load;
  load.tip_link = scenario->tip_link;
  load.X_TipE = scenario->X_TipE;
  auto loaded = model::RobotModel::LoadUrdfFile(scenario->robot_urdf, load);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  auto robot = std::make_shared<const model::RobotModel>(*std::move(loaded));
  PlannerServer server(robot, scene::Scene{});

  planning::PlanRequest r;
  r.type = planning::PlanningType::kPtp;
  r.q_start = scenario->q_start;
  Eigen::VectorXd goal = scenario->q_start;
  goal[0] -= 0.5;
  goal[1] += 0.1;
  r.q_goal = goal;
  r.constraint = planning::HorizontalConstraint{scenario->horizontal.tool_axis_E,
                                                scenario->horizontal.tolerance_rad};
  auto checker = collision::FclCollisionChecker::Create(*robot, scenario->scene);
  ASSERT_TRUE(checker.ok()) << checker.status();
  absl::StatusOr<planning::PlanResult> local = planning::Plan(*robot, **checker, r);
  ASSERT_TRUE(local.ok()) << local.status();
  ASSERT_GT(local->stats.cd_queries, 10u);

  v1::PlanRequest wire;
  PlanRequestToProto(r, &scenario->scene, server.model_hash(), robot->content_hash(), &wire);
  v1::PlanResponse response;
  grpc::Status s = CallPlan(server.stub(), wire, &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  ExpectSamePlan(*local, response);
  EXPECT_EQ(collision::CheckerHash(response.model_hash(), response.scene_hash()),
            (*checker)->checker_hash());
}

}  // namespace
}  // namespace vrc::rpc
