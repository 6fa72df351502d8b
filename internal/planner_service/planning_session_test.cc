// PlanningSession without gRPC: a fake machine box, the in-process checker factory on the planar
// two-link arm, injected deadline and cancellation, and a fake clock (elapsed times are 0).
#include "internal/planner_service/planning_session.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "internal/collision/allowed_collision_matrix.h"
#include "internal/collision/fcl_checker.h"
#include "internal/common/check.h"
#include "internal/testing/test_robots.h"
#include "prometheus/registry.h"

namespace vrc::planner {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::StartsWith;

constexpr char kBox[] = "box:50053";

// Answers as configured and records what the session asked.
class FakeBox final : public MachineBoxPort {
 public:
  const std::string& address() const override { return address_; }
  absl::StatusOr<BoxState> WaitForRest(absl::Duration timeout, double tolerance) override {
    ++waits;
    waited_timeout = timeout;
    waited_tolerance = tolerance;
    return state;
  }
  absl::Status CheckStart(absl::Span<const double> requested,
                          const BoxState& /*state*/) const override {
    checked_start.assign(requested.begin(), requested.end());
    return start_check;
  }
  absl::StatusOr<ExecutionSummary> Execute(const interpolation::Trajectory& trajectory,
                                           double cycle_s, const std::string& client_id,
                                           const ExecutionObserver& observer) override {
    return Play(trajectory, cycle_s, client_id, 0, observer);
  }
  absl::StatusOr<ExecutionSummary> Stream(const interpolation::Trajectory& trajectory,
                                          double cycle_s, const std::string& client_id,
                                          int lead_cycles,
                                          const ExecutionObserver& observer) override {
    streamed = true;
    return Play(trajectory, cycle_s, client_id, lead_cycles, observer);
  }

  absl::StatusOr<BoxState> state = BoxState{{"j1", "j2"}, {-0.801, 0.3005}, 0.004};
  absl::Status start_check;
  std::vector<ExecutionProgress> cycles;  // shown to the observer, in order
  absl::StatusOr<ExecutionSummary> outcome = ExecutionSummary{3, 0.002};

  int waits = 0;
  absl::Duration waited_timeout;
  double waited_tolerance = 0;
  mutable std::vector<double> checked_start;
  bool streamed = false;
  interpolation::Trajectory played;
  double played_cycle_s = 0;
  std::string played_client_id;
  int played_lead_cycles = 0;

 private:
  absl::StatusOr<ExecutionSummary> Play(const interpolation::Trajectory& trajectory, double cycle_s,
                                        const std::string& client_id, int lead_cycles,
                                        const ExecutionObserver& observer) {
    played = trajectory;
    played_cycle_s = cycle_s;
    played_client_id = client_id;
    played_lead_cycles = lead_cycles;
    for (const ExecutionProgress& p : cycles) {
      if (observer && !observer(p)) {
        return absl::CancelledError(
            absl::StrCat("machine box ", kBox, ": execution cancelled by the caller"));
      }
    }
    return outcome;
  }

  const std::string address_ = kBox;
};

// What the decoder was asked, and the request it hands out.
struct FakeDecoder {
  planning::PlanRequest request;
  std::optional<scene::Scene> scene;
  absl::Status error;
  int calls = 0;
  std::optional<ExecutionStart> start;
};

class PlanningSessionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    robot_ = std::make_shared<const model::RobotModel>(vrc::testing::TwoLinkArm());
    pillar_ = vrc::testing::PillarInFront();
    metrics_ = std::make_shared<PlannerMetrics>(registry_);
    box_ = std::make_shared<FakeBox>();

    fcl_.acm = collision::ComputeAllowedCollisionMatrix(*robot_);
    options_.robot = robot_;
    options_.collision_model_hash = collision::CollisionModelHash(*robot_, 0.0, *fcl_.acm);
    options_.default_scene = pillar_;
    CheckerFactory in_process = MakeInProcessCheckerFactory(robot_, fcl_, 4, metrics_);
    options_.checker_factory = [this, in_process](const scene::Scene& scene,
                                                  const std::string& scene_hash) {
      factory_scene_hashes_.push_back(scene_hash);
      return in_process(scene, scene_hash);
    };
    options_.metrics = metrics_;
    options_.machinebox = box_;
    options_.rest_timeout = absl::Seconds(2);
    options_.rest_tolerance = 0.002;
    options_.stream_lead_cycles = 7;
    options_.clock = &clock_;

    decoder_.request.type = planning::PlanningType::kPtp;
    decoder_.request.q_start = Eigen::Vector2d(-0.8, 0.3);
    decoder_.request.q_goal = Eigen::Vector2d(0.8, -0.3);
    decoder_.request.seed = 3;
    decoder_.scene = scene::Scene{};  // no obstacles: the PTP move goes through
  }

  PlanCall Call(ExecuteMode execute = ExecuteMode::kNone) {
    PlanCall call;
    call.execute = execute;
    call.execute_name = execute == ExecuteMode::kStream ? "EXECUTE_MODE_STREAM"
                        : execute == ExecuteMode::kNone ? "EXECUTE_MODE_NONE"
                                                        : "EXECUTE_MODE_AFTER_PLANNING";
    if (execute == ExecuteMode::kNone) call.start = {-0.8, 0.3};
    call.robot_hash = robot_->content_hash();
    call.model_hash = options_.collision_model_hash;
    call.decode = [this](const ExecutionStart* start) -> absl::StatusOr<PlanInput> {
      ++decoder_.calls;
      if (!decoder_.error.ok()) return decoder_.error;
      PlanInput input{decoder_.request, decoder_.scene};
      if (start != nullptr) {
        decoder_.start = *start;
        input.request.q_start =
            Eigen::Map<const Eigen::VectorXd>(start->q_start.data(), start->q_start.size());
        input.request.timing.cycle_s = start->cycle_s;
      }
      return input;
    };
    return call;
  }

  CallHooks Hooks() {
    CallHooks hooks;
    hooks.deadline_passed = [this] { return deadline_passed_(); };
    hooks.cancelled = [this] { return cancelled_(); };
    return hooks;
  }

  absl::StatusOr<PlanReport> Plan(const PlanCall& call,
                                  const ProgressObserver& on_progress = nullptr) {
    return PlanningSession(options_).Plan(call, Hooks(), on_progress);
  }

  // plans_total{type, result}; 0 when absent.
  double Plans(const std::string& type, const std::string& result) {
    for (const prometheus::MetricFamily& family : registry_.Collect()) {
      if (family.name != "vrc_planner_plans_total") continue;
      for (const prometheus::ClientMetric& m : family.metric) {
        int matched = 0;
        for (const prometheus::ClientMetric::Label& l : m.label) {
          matched +=
              (l.name == "type" && l.value == type) || (l.name == "result" && l.value == result);
        }
        if (matched == 2) return m.counter.value;
      }
    }
    return 0;
  }

  std::shared_ptr<const model::RobotModel> robot_;
  scene::Scene pillar_;
  prometheus::Registry registry_;
  std::shared_ptr<PlannerMetrics> metrics_;
  std::shared_ptr<FakeBox> box_;
  collision::FclOptions fcl_;
  FakeClock clock_;
  PlanningSessionOptions options_;
  std::vector<std::string> factory_scene_hashes_;
  FakeDecoder decoder_;
  std::function<bool()> deadline_passed_ = [] { return false; };
  std::function<bool()> cancelled_ = [] { return false; };
};

TEST_F(PlanningSessionTest, PlansTheDecodedRequestInItsSceneAsInProcess) {
  absl::StatusOr<PlanReport> report = Plan(Call());
  ASSERT_TRUE(report.ok()) << report.status();
  auto checker = collision::FclCollisionChecker::Create(*robot_, scene::Scene{});
  ASSERT_TRUE(checker.ok()) << checker.status();
  absl::StatusOr<planning::PlanResult> local = planning::Plan(*robot_, **checker, decoder_.request);
  ASSERT_TRUE(local.ok()) << local.status();
  ASSERT_EQ(report->result.trajectory.points.size(), local->trajectory.points.size());
  for (size_t k = 0; k < local->trajectory.points.size(); ++k) {
    EXPECT_EQ(report->result.trajectory.points[k].positions, local->trajectory.points[k].positions);
  }
  EXPECT_EQ(report->result.stats.cd_queries, local->stats.cd_queries);
  EXPECT_EQ(report->scene_hash, scene::SceneHash(scene::Scene{}));
  EXPECT_THAT(factory_scene_hashes_, ElementsAre(scene::SceneHash(scene::Scene{})));
  EXPECT_EQ(report->cycle_s, decoder_.request.timing.cycle_s);
  EXPECT_EQ(report->seed, 3u);
  EXPECT_TRUE(report->measured_start.empty());
  EXPECT_EQ(decoder_.calls, 1);
  EXPECT_FALSE(decoder_.start.has_value()) << "no execution: the request as sent";
  EXPECT_EQ(box_->waits, 0);
  EXPECT_EQ(Plans("ptp", "ok"), 1);
}

TEST_F(PlanningSessionTest, WithoutASceneTheDefaultSceneIsUsed) {
  decoder_.scene.reset();
  absl::StatusOr<PlanReport> report = Plan(Call());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(report.status().message()), HasSubstr("vs pillar"));
  EXPECT_THAT(factory_scene_hashes_, ElementsAre(scene::SceneHash(pillar_)));
  EXPECT_EQ(Plans("ptp", "failed_precondition"), 1);
}

TEST_F(PlanningSessionTest, APassedDeadlineStopsBeforeAnything) {
  deadline_passed_ = [] { return true; };
  absl::StatusOr<PlanReport> report = Plan(Call(ExecuteMode::kAfterPlanning));
  EXPECT_EQ(report.status(),
            absl::DeadlineExceededError("the deadline passed before planning started"));
  EXPECT_EQ(box_->waits, 0);
  EXPECT_EQ(decoder_.calls, 0);
  EXPECT_EQ(Plans("unknown", "deadline_exceeded"), 1);
}

// Requests that would take memory without bound are refused before any work: a Kmax over the
// tree's bound, an interpolation cycle of 1e-4 s (made 187 MB of samples).
TEST_F(PlanningSessionTest, UnboundedRequestsAreRefusedUpFront) {
  decoder_.request.type = planning::PlanningType::kRrt;
  decoder_.request.rrt.max_iterations = 2'147'483'647;
  absl::StatusOr<PlanReport> report = Plan(Call());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(report.status().message()),
              HasSubstr("RRT Kmax must be in 1..1000000 (the tree's memory bound)"));
  decoder_.request.rrt.max_iterations = 1000;
  decoder_.request.type = planning::PlanningType::kPtp;
  decoder_.request.timing.cycle_s = 1e-4;
  report = Plan(Call());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(report.status().message()),
              HasSubstr("cycle_s = 0.0001 s must be in [0.001, 1] s"));
}

// Steps of 1e-4 rad towards a goal 1.6 rad away around the pillar: a search of many minutes.
planning::PlanRequest EndlessSearch(planning::PlanRequest r) {
  r.type = planning::PlanningType::kRrt;
  r.rrt.step = 1e-4;
  r.rrt.goal_distance_m = 1e-6;
  r.rrt.max_iterations = planning::kMaxRrtIterations;  // runs until stopped
  return r;
}

TEST_F(PlanningSessionTest, ADeadlineDuringTheSearchIsDeadlineExceeded) {
  decoder_.request = EndlessSearch(decoder_.request);
  decoder_.scene = pillar_;
  int asked = 0;
  deadline_passed_ = [&] { return ++asked > 50; };
  absl::StatusOr<PlanReport> report = Plan(Call());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_THAT(std::string(report.status().message()),
              StartsWith("deadline exceeded after 0 s: RRT stopped"));
  EXPECT_EQ(Plans("rrt", "deadline_exceeded"), 1);
}

TEST_F(PlanningSessionTest, TheCallerGoingAwayIsCancelled) {
  decoder_.request = EndlessSearch(decoder_.request);
  decoder_.scene = pillar_;
  cancelled_ = [] { return true; };
  absl::StatusOr<PlanReport> report = Plan(Call());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kCancelled);
  EXPECT_THAT(std::string(report.status().message()),
              StartsWith("the client cancelled the plan: RRT stopped"));
  EXPECT_EQ(Plans("rrt", "cancelled"), 1);
}

TEST_F(PlanningSessionTest, AProgressEventThatCannotBeDeliveredIsCancelled) {
  decoder_.request = EndlessSearch(decoder_.request);
  decoder_.scene = pillar_;
  options_.progress_every = 10;
  std::vector<int> iterations;
  absl::StatusOr<PlanReport> report =
      Plan(Call(), [&](const planning::RrtProgress& p, double elapsed_s) {
        iterations.push_back(p.iteration);
        EXPECT_EQ(elapsed_s, 0);
        return iterations.size() < 3;
      });
  EXPECT_EQ(report.status().code(), absl::StatusCode::kCancelled);
  EXPECT_THAT(std::string(report.status().message()),
              StartsWith("the client cancelled the plan: "));
  EXPECT_THAT(iterations, ElementsAre(10, 20, 30));
}

TEST_F(PlanningSessionTest, ExecutionWithoutABoxIsRefused) {
  options_.machinebox = nullptr;
  absl::StatusOr<PlanReport> report = Plan(Call(ExecuteMode::kStream));
  EXPECT_EQ(report.status(),
            absl::FailedPreconditionError("execute EXECUTE_MODE_STREAM: the planner has no machine "
                                          "box (start it with --machinebox HOST:PORT)"));
  EXPECT_EQ(decoder_.calls, 0);
}

TEST_F(PlanningSessionTest, AnExecutionPlansFromTheMeasuredStartAtTheBoxCycle) {
  absl::StatusOr<PlanReport> report = Plan(Call(ExecuteMode::kAfterPlanning));
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(box_->waits, 1);
  EXPECT_EQ(box_->waited_timeout, absl::Seconds(2));
  EXPECT_EQ(box_->waited_tolerance, 0.002);
  EXPECT_TRUE(box_->checked_start.empty()) << "the call named no start";
  ASSERT_TRUE(decoder_.start.has_value());
  EXPECT_THAT(decoder_.start->q_start, ElementsAre(-0.801, 0.3005));
  EXPECT_EQ(decoder_.start->cycle_s, 0.004) << "the call has no cycle: the box's";
  EXPECT_THAT(report->measured_start, ElementsAre(-0.801, 0.3005));
  EXPECT_EQ(report->cycle_s, 0.004);
  EXPECT_EQ(report->result.trajectory.points.front().positions, Eigen::Vector2d(-0.801, 0.3005));

  // A start the box accepts is checked and then replaced by the measured one; a cycle the call
  // names is kept when the whole trajectory is played.
  PlanCall call = Call(ExecuteMode::kAfterPlanning);
  call.start = {-0.8, 0.3};
  call.cycle_s = 0.01;
  report = Plan(call);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_THAT(box_->checked_start, ElementsAre(-0.8, 0.3));
  EXPECT_THAT(decoder_.start->q_start, ElementsAre(-0.801, 0.3005));
  EXPECT_EQ(decoder_.start->cycle_s, 0.01);
}

TEST_F(PlanningSessionTest, AStartTheBoxRefusesEndsTheRequest) {
  box_->start_check = absl::FailedPreconditionError(
      "start joint 'j1' = 0.3 but the arm is at -0.801 (machine box start tolerance 0.005): plan "
      "from the measured position");
  PlanCall call = Call(ExecuteMode::kAfterPlanning);
  call.start = {0.3, 0.3};
  absl::StatusOr<PlanReport> report = Plan(call);
  EXPECT_EQ(report.status(), box_->start_check);
  EXPECT_THAT(box_->checked_start, ElementsAre(0.3, 0.3));
  EXPECT_EQ(decoder_.calls, 0);
  EXPECT_EQ(Plans("unknown", "failed_precondition"), 1);
}

TEST_F(PlanningSessionTest, ABoxWithAnotherJointCountIsRefused) {
  box_->state = BoxState{{"a1", "a2", "a3"}, {0, 0, 0}, 0.004};
  absl::StatusOr<PlanReport> report = Plan(Call(ExecuteMode::kAfterPlanning));
  EXPECT_EQ(report.status(),
            absl::FailedPreconditionError(
                "machine box box:50053 reports 3 joints, the planner's robot planar2 has 2"));
}

TEST_F(PlanningSessionTest, TheBoxsErrorsPassThrough) {
  box_->state = absl::UnavailableError("machine box box:50053: connection refused");
  absl::StatusOr<PlanReport> report = Plan(Call(ExecuteMode::kAfterPlanning));
  EXPECT_EQ(report.status(), absl::UnavailableError("machine box box:50053: connection refused"));
}

TEST_F(PlanningSessionTest, AStreamMustUseTheBoxCycle) {
  PlanCall call = Call(ExecuteMode::kStream);
  call.cycle_s = 0.01;
  absl::StatusOr<PlanReport> report = Plan(call);
  EXPECT_EQ(report.status(),
            absl::InvalidArgumentError("cycle_s 0.01 differs from the machine box's cycle 0.004 "
                                       "s: a stream sends one sample per box cycle"));
  EXPECT_EQ(decoder_.calls, 0);
  call.cycle_s = 0.004 + 1e-12;
  report = Plan(call);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->cycle_s, 0.004 + 1e-12);
}

TEST_F(PlanningSessionTest, HashesOfAnotherRobotOrModelAreRefusedBeforeDecoding) {
  decoder_.error = absl::InvalidArgumentError("start.values[1] is NaN");
  PlanCall call = Call();
  call.robot_hash = "4567";
  absl::StatusOr<PlanReport> report = Plan(call);
  EXPECT_EQ(report.status(),
            absl::FailedPreconditionError(absl::StrCat(
                "robot_hash 4567 does not match the planner's robot ", robot_->content_hash(),
                " (robot planar2): kinematics, limits, geometry or TCP differ")));
  call = Call();
  call.model_hash = "0123abcd";
  report = Plan(call);
  EXPECT_EQ(
      report.status(),
      absl::FailedPreconditionError(absl::StrCat(
          "model_hash 0123abcd does not match the planner's model ", options_.collision_model_hash,
          " (robot planar2): padding, allowed-collision matrix or collision geometry "
          "differ")));
  EXPECT_EQ(decoder_.calls, 0);
  EXPECT_EQ(Plans("unknown", "failed_precondition"), 2);
  // Empty hashes are not checked; the decoder's error is the request's.
  call = Call();
  call.robot_hash.clear();
  call.model_hash.clear();
  EXPECT_EQ(Plan(call).status(), decoder_.error);
  EXPECT_EQ(Plans("unknown", "invalid_argument"), 1);
}

TEST_F(PlanningSessionTest, TheFactorysErrorsPassThrough) {
  options_.checker_factory =
      [](const scene::Scene&,
         const std::string&) -> absl::StatusOr<std::unique_ptr<collision::CollisionChecker>> {
    return absl::UnavailableError("no collision pod answers");
  };
  EXPECT_EQ(Plan(Call()).status(), absl::UnavailableError("no collision pod answers"));
  EXPECT_EQ(Plans("ptp", "unavailable"), 1);
}

TEST_F(PlanningSessionTest, AnExecutionPlaysThePlanAndRelaysItsCycles) {
  const PlanningSession session(options_);
  PlanCall call = Call(ExecuteMode::kAfterPlanning);
  absl::StatusOr<PlanReport> report = session.Plan(call, Hooks(), nullptr);
  ASSERT_TRUE(report.ok()) << report.status();
  report->result.trajectory.joint_names.clear();  // the session names the joints for the box
  ExecutionProgress first;
  first.cycle = 41;
  first.mode = BoxMode::kTrajectory;
  box_->cycles = {first, first};
  std::vector<int64_t> relayed;
  absl::StatusOr<ExecutionSummary> summary =
      session.Execute(call, *report, Hooks(), [&](const ExecutionProgress& p) {
        relayed.push_back(p.cycle);
        return true;
      });
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ(summary->cycles, 3);
  EXPECT_EQ(summary->max_following_error, 0.002);
  EXPECT_THAT(relayed, ElementsAre(41, 41));
  EXPECT_FALSE(box_->streamed);
  EXPECT_EQ(box_->played_client_id, "planner");
  EXPECT_EQ(box_->played_cycle_s, report->cycle_s);
  EXPECT_THAT(box_->played.joint_names, ElementsAre("j1", "j2"));
  ASSERT_EQ(box_->played.points.size(), report->result.trajectory.points.size());
  EXPECT_EQ(box_->played.points.back().positions,
            report->result.trajectory.points.back().positions);

  call = Call(ExecuteMode::kStream);
  call.client_id = "hmi";
  report = session.Plan(call, Hooks(), nullptr);
  ASSERT_TRUE(report.ok()) << report.status();
  summary = session.Execute(call, *report, Hooks(), nullptr);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_TRUE(box_->streamed);
  EXPECT_EQ(box_->played_client_id, "hmi");
  EXPECT_EQ(box_->played_lead_cycles, 7);

  box_->outcome = absl::AbortedError("machine box box:50053: setpoint stream aborted: stall");
  EXPECT_EQ(session.Execute(call, *report, Hooks(), nullptr).status(), box_->outcome.status());
}

TEST_F(PlanningSessionTest, TheCallerGoingAwayDuringAnExecutionStopsIt) {
  const PlanningSession session(options_);
  const PlanCall call = Call(ExecuteMode::kAfterPlanning);
  absl::StatusOr<PlanReport> report = session.Plan(call, Hooks(), nullptr);
  ASSERT_TRUE(report.ok()) << report.status();
  box_->cycles.resize(3);
  const absl::Status gone = absl::CancelledError(
      "the client went away during the execution: machine box box:50053: execution cancelled by "
      "the caller");
  int seen = 0;
  EXPECT_EQ(
      session.Execute(call, *report, Hooks(), [&](const ExecutionProgress&) { return ++seen < 2; })
          .status(),
      gone);
  EXPECT_EQ(seen, 2);
  cancelled_ = [] { return true; };
  seen = 0;
  EXPECT_EQ(
      session.Execute(call, *report, Hooks(), [&](const ExecutionProgress&) { return ++seen > 0; })
          .status(),
      gone);
  EXPECT_EQ(seen, 0) << "asked before relaying";
}

TEST_F(PlanningSessionTest, APlanIsInFlightWhileItRuns) {
  auto in_flight = [&] {
    for (const prometheus::MetricFamily& family : registry_.Collect()) {
      if (family.name == "vrc_planner_plans_in_flight") return family.metric.at(0).gauge.value;
    }
    return -1.0;
  };
  decoder_.request.type = planning::PlanningType::kRrt;
  decoder_.scene = pillar_;
  options_.progress_every = 1;
  std::vector<double> seen;
  absl::StatusOr<PlanReport> report = Plan(Call(), [&](const planning::RrtProgress&, double) {
    seen.push_back(in_flight());
    return true;
  });
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_FALSE(seen.empty());
  EXPECT_EQ(seen.front(), 1);
  EXPECT_EQ(in_flight(), 0);
  box_->state = absl::UnavailableError("machine box box:50053: connection refused");
  EXPECT_FALSE(Plan(Call(ExecuteMode::kStream)).ok());
  EXPECT_EQ(in_flight(), 0) << "after a refusal too";
}

TEST(PlanningSessionOptionsTest, BadValuesNameThePlannersFlag) {
  PlanningSessionOptions options;
  EXPECT_TRUE(ValidatePlanningSessionOptions(options).ok());
  options.progress_every = 0;
  EXPECT_EQ(ValidatePlanningSessionOptions(options),
            absl::InvalidArgumentError("--progress-every must be >= 1"));
  options.progress_every = 1;
  options.stream_lead_cycles = 0;
  EXPECT_EQ(ValidatePlanningSessionOptions(options),
            absl::InvalidArgumentError("--stream-lead-cycles 0 must be >= 1"));
}

// The in-process factory keeps max_scenes checkers, dropping the least recently used.
TEST_F(PlanningSessionTest, TheInProcessFactoryBuildsAScenesCheckerOnce) {
  auto builds = [&] {
    for (const prometheus::MetricFamily& family : registry_.Collect()) {
      if (family.name == "vrc_planner_scene_checkers_built_total") {
        return family.metric[0].counter.value;
      }
    }
    return -1.0;
  };
  const CheckerFactory factory = MakeInProcessCheckerFactory(robot_, fcl_, 2, metrics_);
  const scene::Scene none;
  auto get = [&](const scene::Scene& scene) {
    absl::StatusOr<std::unique_ptr<collision::CollisionChecker>> checker =
        factory(scene, scene::SceneHash(scene));
    VRC_CHECK(checker.ok());
  };
  get(none);
  get(pillar_);
  get(none);
  EXPECT_EQ(builds(), 2);
  scene::Scene wall = pillar_;
  wall.objects[0].geometry.X_FG.translation().y() = 0.3;
  get(wall);     // drops the pillar's, used longest ago
  get(none);     // kept
  get(pillar_);  // built again
  EXPECT_EQ(builds(), 4);
}

}  // namespace
}  // namespace vrc::planner

namespace vrc::planner {
namespace {

// A shared cell: this session's robot (arm_right) stands 1.2 m from arm_left, facing it, so that
// its PTP move (joint 1 from -0.8 through 0 to 0.8, joint 2 from 0.3 through 0 to -0.3) sweeps
// through the place where arm_left's stretched-out arm (q = 0) reaches.
class PlanningSessionCellTest : public PlanningSessionTest {
 protected:
  void SetUp() override {
    PlanningSessionTest::SetUp();
    cell_ = std::make_shared<Cell>("table", 0.0, &clock_);
    options_.cell = cell_;
    options_.robot_name = "arm_right";
    options_.X_WB.translation() = Eigen::Vector3d(1.2, 0, 0);
    options_.X_WB.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    left_ = CellMember{"arm_left", robot_, Eigen::Isometry3d::Identity()};
  }

  // arm_left's motion from q0 to q1 in 1 s (sampled every 10 ms), then 9 s at rest at q1.
  static interpolation::Trajectory LeftMotion(const Eigen::Vector2d& q0,
                                              const Eigen::Vector2d& q1) {
    interpolation::Trajectory trajectory;
    for (int i = 0; i <= 100; ++i) {
      interpolation::TrajectoryPoint p;
      p.time_from_start_s = i * 0.01;
      p.positions = q0 + (i / 100.0) * (q1 - q0);
      trajectory.points.push_back(p);
    }
    interpolation::TrajectoryPoint rest = trajectory.points.back();
    rest.time_from_start_s = 10;
    trajectory.points.push_back(rest);
    return trajectory;
  }

  std::shared_ptr<Cell> cell_;
  CellMember left_;
  const Eigen::Vector2d stretched_{0, 0};
  const Eigen::Vector2d up_{M_PI / 2, 0};
};

TEST_F(PlanningSessionCellTest, AMotionThatWouldTouchARunningOneIsRefusedAndNothingMoves) {
  ASSERT_TRUE(cell_->Begin(left_, LeftMotion(stretched_, stretched_)).ok());
  const PlanningSession session(options_);
  const PlanCall call = Call(ExecuteMode::kAfterPlanning);
  absl::StatusOr<PlanReport> report = session.Plan(call, Hooks(), nullptr);
  ASSERT_TRUE(report.ok()) << report.status();
  const absl::Status refused = session.Execute(call, *report, Hooks(), nullptr).status();
  EXPECT_EQ(refused.code(), absl::StatusCode::kFailedPrecondition) << refused;
  EXPECT_THAT(std::string(refused.message()),
              StartsWith("robot arm_right would touch arm_left at t="));
  EXPECT_THAT(std::string(refused.message()), HasSubstr("; arm_left's motion ends in 10.000 s"));
  EXPECT_TRUE(box_->played.points.empty());               // the box got no frame
  EXPECT_DOUBLE_EQ(cell_->OthersBusyFor("arm_left"), 0);  // and arm_right is not running
}

TEST_F(PlanningSessionCellTest, MotionsThatDoNotTouchRunAtOnce) {
  ASSERT_TRUE(cell_->Begin(left_, LeftMotion(up_, up_)).ok());
  const PlanningSession session(options_);
  const PlanCall call = Call(ExecuteMode::kAfterPlanning);
  absl::StatusOr<PlanReport> report = session.Plan(call, Hooks(), nullptr);
  ASSERT_TRUE(report.ok()) << report.status();
  // While the box plays it, arm_right's motion is in the cell.
  box_->cycles.resize(1);
  double busy_for_left_s = -1;
  const absl::StatusOr<ExecutionSummary> summary =
      session.Execute(call, *report, Hooks(), [&](const ExecutionProgress&) {
        busy_for_left_s = cell_->OthersBusyFor("arm_left");
        return true;
      });
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_FALSE(box_->played.points.empty());
  EXPECT_DOUBLE_EQ(busy_for_left_s, report->result.trajectory.duration_s());
  EXPECT_DOUBLE_EQ(cell_->OthersBusyFor("arm_left"), 0);  // ended with the box call
}

TEST_F(PlanningSessionCellTest, AWaitingMotionStartsOnceTheOtherIsOutOfTheWay) {
  ASSERT_TRUE(cell_->Begin(left_, LeftMotion(stretched_, up_)).ok());  // up within 1 s
  const PlanningSession session(options_);
  PlanCall call = Call(ExecuteMode::kAfterPlanning);
  call.wait_for_cell = true;
  absl::StatusOr<PlanReport> report = session.Plan(call, Hooks(), nullptr);
  ASSERT_TRUE(report.ok()) << report.status();
  const MonoTime before = clock_.Now();
  const absl::StatusOr<ExecutionSummary> summary = session.Execute(call, *report, Hooks(), nullptr);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_FALSE(box_->played.points.empty());
  const double waited_s = std::chrono::duration<double>(clock_.Now() - before).count();
  EXPECT_GT(waited_s, 0.1);
  EXPECT_LE(waited_s, 1.0);

  // Waiting ends at the caller's deadline, with the refusal.
  box_->played = {};
  ASSERT_TRUE(cell_->Begin(left_, LeftMotion(stretched_, stretched_)).ok());
  int asked = 0;
  deadline_passed_ = [&] { return ++asked > 3; };
  EXPECT_EQ(session.Execute(call, *report, Hooks(), nullptr).status().code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(box_->played.points.empty());
}

}  // namespace
}  // namespace vrc::planner
