// Property tests (rapidcheck): invariants over random inputs where they are sharper than
// examples.
//   - The proto conversions (rpc/convert.h, planner_service/plan_convert.h) round-trip joint
//     vectors, batches, poses, scenes, trajectories and planning requests bit for bit.
//   - FclCollisionChecker's batch entry points (AreConfigurationsFree, FirstFreeConfiguration,
//     FirstFreeConfigurationWithMotion) give the verdicts of its single-configuration checks, on
//     random configurations of the bundled arm in the Pick & Place workspace.
//   - The machine box: a trajectory its setpoint check (CheckStep, cycle by cycle) refuses, or that
//     the controller refuses for any reason, puts no motion frame (SETMOVE, STARTMOVE) on the CAN
//     bus, and the simulated modules do not move; one it accepts plays to the end without a fault.
// Each property runs rapidcheck's default 100 cases (RC_PARAMS overrides, e.g.
// RC_PARAMS="seed=7 max_success=1000"); the seed of a failure is printed with the shrunk case.
#include <gtest/gtest.h>
#include <rapidcheck.h>
#include <rapidcheck/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "internal/canbus/virtual_bus.h"
#include "internal/collision/fcl_checker.h"
#include "internal/common/check.h"
#include "internal/common/clock.h"
#include "internal/drives/powercube_group.h"
#include "internal/drives/powercube_protocol.h"
#include "internal/drives/simulated_powercube.h"
#include "internal/machine/machine_config.h"
#include "internal/machine/motion_controller.h"
#include "internal/machine/setpoint_check.h"
#include "internal/planner_service/plan_convert.h"
#include "internal/rpc/convert.h"
#include "internal/scene/scene.h"
#include "internal/testing/test_robots.h"
#include "vrc/v1/common.pb.h"
#include "vrc/v1/planner.pb.h"

namespace vrc {
namespace {

// --- Generators ---------------------------------------------------------------------------

// A double in [lo, hi] on a grid of 2^20 steps (rapidcheck has no ranged double generator).
double InRange(double lo, double hi) {
  constexpr int kSteps = 1 << 20;
  const int k = *rc::gen::inRange(0, kSteps + 1);
  return lo + (hi - lo) * (static_cast<double>(k) / kSteps);
}

// Any finite double, all bit patterns of the exponent's range included (not only a grid).
double AnyFinite() {
  return *rc::gen::suchThat(rc::gen::arbitrary<double>(),
                            [](double x) { return std::isfinite(x); });
}

Eigen::VectorXd Vector(int n, double lo, double hi) {
  Eigen::VectorXd v(n);
  for (int i = 0; i < n; ++i) v[i] = InRange(lo, hi);
  return v;
}

Eigen::VectorXd AnyFiniteVector(int n) {
  Eigen::VectorXd v(n);
  for (int i = 0; i < n; ++i) v[i] = AnyFinite();
  return v;
}

// A rigid transform: a random unit quaternion's rotation and a translation within 10 m.
Eigen::Isometry3d Pose() {
  Eigen::Vector4d c;
  do {
    c = Vector(4, -1, 1);
  } while (c.norm() < 1e-3);
  const Eigen::Quaterniond q = Eigen::Quaterniond(c[0], c[1], c[2], c[3]).normalized();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = q.toRotationMatrix();
  X.translation() = Vector(3, -10, 10);
  return X;
}

geometry::Geometry Geometry() {
  geometry::Geometry g;
  g.X_FG = Pose();
  switch (*rc::gen::inRange(0, 4)) {
    case 0:
      g.shape = geometry::Box{Vector(3, 1e-3, 2)};
      break;
    case 1:
      g.shape = geometry::Sphere{InRange(1e-3, 1)};
      break;
    case 2:
      g.shape = geometry::Cylinder{InRange(1e-3, 1), InRange(1e-3, 2)};
      break;
    default: {
      auto mesh = std::make_shared<geometry::TriangleMesh>();
      const int vertices = *rc::gen::inRange(3, 8);
      for (int i = 0; i < vertices; ++i) mesh->vertices.push_back(Vector(3, -1, 1));
      const int triangles = *rc::gen::inRange(1, 6);
      for (int t = 0; t < triangles; ++t) {
        mesh->triangles.emplace_back(*rc::gen::inRange(0, vertices), *rc::gen::inRange(0, vertices),
                                     *rc::gen::inRange(0, vertices));
      }
      g.shape = geometry::Mesh{"generated", std::move(mesh)};
    }
  }
  return g;
}

scene::Scene Scene() {
  scene::Scene s;
  const int objects = *rc::gen::inRange(0, 6);
  for (int i = 0; i < objects; ++i) {
    s.objects.push_back({"object_" + std::to_string(i), Geometry()});
  }
  const int attached = *rc::gen::inRange(0, 3);
  for (int i = 0; i < attached; ++i) {
    scene::AttachedObject a;
    a.name = "attached_" + std::to_string(i);
    a.link = *rc::gen::element<std::string>("tool", "link_6", "link_3");
    a.geometry = Geometry();
    if (*rc::gen::arbitrary<bool>()) a.touch_links = {a.link, "link_5"};
    s.attached.push_back(std::move(a));
  }
  return s;
}

bool BitEqual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
  for (Eigen::Index i = 0; i < a.size(); ++i) {
    // Compares the bits (so that -0.0 and 0.0 differ), as "bit for bit" promises.
    if (std::signbit(a.data()[i]) != std::signbit(b.data()[i]) || a.data()[i] != b.data()[i]) {
      return false;
    }
  }
  return true;
}

// --- Conversions round-trip ----------------------------------------------------------------

RC_GTEST_PROP(ConvertRoundTrip, JointsAndBatches, ()) {
  const int n = *rc::gen::inRange(1, 12);
  const Eigen::VectorXd q = AnyFiniteVector(n);
  v1::JointVector proto;
  rpc::JointsToProto(q, proto.mutable_values());
  absl::StatusOr<Eigen::VectorXd> back = rpc::JointsFromProto(proto.values(), n, "q");
  RC_ASSERT(back.ok());
  RC_ASSERT(BitEqual(*back, q));

  const int columns = *rc::gen::inRange(1, 10);
  Eigen::MatrixXd batch(n, columns);
  for (int c = 0; c < columns; ++c) batch.col(c) = AnyFiniteVector(n);
  v1::JointVector packed;
  rpc::BatchToProto(batch, packed.mutable_values());
  absl::StatusOr<Eigen::MatrixXd> unpacked =
      rpc::BatchFromProto(packed.values(), n, columns, "batch");
  RC_ASSERT(unpacked.ok());
  RC_ASSERT(BitEqual(*unpacked, batch));
}

RC_GTEST_PROP(ConvertRoundTrip, PosesBitForBit, ()) {
  const Eigen::Isometry3d X = Pose();
  v1::Pose proto;
  rpc::PoseToProto(X, &proto);
  absl::StatusOr<Eigen::Isometry3d> back = rpc::PoseFromProto(proto, "pose");
  RC_ASSERT(back.ok());
  RC_ASSERT(BitEqual(back->matrix(), X.matrix()));
}

RC_GTEST_PROP(ConvertRoundTrip, ScenesKeepTheirHash, ()) {
  const scene::Scene s = Scene();
  v1::Scene proto;
  rpc::SceneToProto(s, &proto);
  absl::StatusOr<scene::Scene> back = rpc::SceneFromProto(proto);
  RC_ASSERT(back.ok());
  RC_ASSERT(scene::SceneHash(*back) == scene::SceneHash(s));
  RC_ASSERT(back->objects.size() == s.objects.size());
  RC_ASSERT(back->attached.size() == s.attached.size());
  for (size_t i = 0; i < s.attached.size(); ++i) {
    RC_ASSERT(back->attached[i].link == s.attached[i].link);
    RC_ASSERT(back->attached[i].touch_links == s.attached[i].touch_links);
  }
}

RC_GTEST_PROP(ConvertRoundTrip, Trajectories, ()) {
  const int n = *rc::gen::inRange(1, 8);
  const int points = *rc::gen::inRange(1, 20);
  const bool with_accelerations = *rc::gen::arbitrary<bool>();
  interpolation::Trajectory t;
  for (int i = 0; i < n; ++i) t.joint_names.push_back("j" + std::to_string(i));
  double time = InRange(0, 1);
  for (int k = 0; k < points; ++k) {
    interpolation::TrajectoryPoint p;
    p.time_from_start_s = time;
    time += InRange(1e-6, 0.1);
    p.positions = AnyFiniteVector(n);
    p.velocities = AnyFiniteVector(n);
    p.accelerations = with_accelerations ? AnyFiniteVector(n) : Eigen::VectorXd();
    t.points.push_back(std::move(p));
  }
  const double cycle_s = InRange(0.001, 0.05);
  v1::Trajectory proto;
  rpc::TrajectoryToProto(t, cycle_s, &proto);
  RC_ASSERT(proto.cycle_s() == cycle_s);
  absl::StatusOr<interpolation::Trajectory> back = rpc::TrajectoryFromProto(proto);
  RC_ASSERT(back.ok());
  RC_ASSERT(back->joint_names == t.joint_names);
  RC_ASSERT(back->points.size() == t.points.size());
  for (size_t k = 0; k < t.points.size(); ++k) {
    const interpolation::TrajectoryPoint& a = t.points[k];
    const interpolation::TrajectoryPoint& b = back->points[k];
    RC_ASSERT(b.time_from_start_s == a.time_from_start_s);
    RC_ASSERT(BitEqual(b.positions, a.positions));
    RC_ASSERT(BitEqual(b.velocities, a.velocities));
    // Accelerations absent from the proto come back as zeros (convert.cc).
    RC_ASSERT(
        BitEqual(b.accelerations, with_accelerations ? a.accelerations : Eigen::VectorXd::Zero(n)));
  }
}

// A request the proto can carry (CheckRequestRepresentable): every setting non-zero.
planning::PlanRequest Request(int n) {
  planning::PlanRequest r;
  r.type = *rc::gen::element(planning::PlanningType::kPtp, planning::PlanningType::kLin,
                             planning::PlanningType::kCirc, planning::PlanningType::kRrt,
                             planning::PlanningType::kConnect);
  r.q_start = Vector(n, -3, 3);
  if (*rc::gen::arbitrary<bool>()) {
    r.q_goal = Vector(n, -3, 3);
  } else {
    r.X_WE_goal = Pose();
  }
  if (r.type == planning::PlanningType::kCirc) r.p_W_via = Vector(3, -1, 1);
  if (*rc::gen::arbitrary<bool>()) {
    planning::HorizontalConstraint c;
    c.tool_axis_E = Vector(3, 0.1, 1).normalized();
    c.tolerance_rad = InRange(0.01, 3);
    r.constraint = c;
  }
  r.timing.cycle_s = InRange(0.001, 0.05);
  r.timing.velocity_scaling = InRange(0.01, 1);
  r.timing.acceleration_scaling = InRange(0.01, 1);
  r.seed = *rc::gen::inRange<uint64_t>(1, 1u << 30);
  r.shortcut_iterations = *rc::gen::inRange(1, 1000);
  r.rrt.step = InRange(0.001, 0.5);
  r.rrt.goal_distance_m = InRange(0.001, 0.5);
  r.rrt.max_iterations = *rc::gen::inRange(1, 150000);
  r.rrt.max_candidates = *rc::gen::inRange(0, 100);
  r.rrt.check_edges = *rc::gen::arbitrary<bool>();
  r.rrt.memoize_verdicts = *rc::gen::arbitrary<bool>();
  r.connect.max_iterations = *rc::gen::inRange(1, 100000);
  r.connect.range = InRange(0, 2);
  return r;
}

RC_GTEST_PROP(ConvertRoundTrip, PlanRequests, ()) {
  const int n = *rc::gen::inRange(1, 8);
  const planning::PlanRequest r = Request(n);
  RC_PRE(rpc::CheckRequestRepresentable(r).ok());
  const scene::Scene s = Scene();
  v1::PlanRequest proto;
  rpc::PlanRequestToProto(r, &s, "model", "robot", &proto);
  absl::StatusOr<rpc::DecodedPlanRequest> decoded = rpc::PlanRequestFromProto(proto, n);
  RC_ASSERT(decoded.ok());
  const planning::PlanRequest& d = decoded->request;
  RC_ASSERT(d.type == r.type);
  RC_ASSERT(BitEqual(d.q_start, r.q_start));
  RC_ASSERT(d.q_goal.has_value() == r.q_goal.has_value());
  if (r.q_goal.has_value()) RC_ASSERT(BitEqual(*d.q_goal, *r.q_goal));
  RC_ASSERT(d.X_WE_goal.has_value() == r.X_WE_goal.has_value());
  if (r.X_WE_goal.has_value()) RC_ASSERT(BitEqual(d.X_WE_goal->matrix(), r.X_WE_goal->matrix()));
  RC_ASSERT(d.constraint.has_value() == r.constraint.has_value());
  RC_ASSERT(d.seed == r.seed);
  RC_ASSERT(d.timing.cycle_s == r.timing.cycle_s);
  RC_ASSERT(d.rrt.max_iterations == r.rrt.max_iterations);
  RC_ASSERT(decoded->scene.has_value());
  RC_ASSERT(scene::SceneHash(*decoded->scene) == scene::SceneHash(s));
  RC_ASSERT(decoded->model_hash == "model");
  RC_ASSERT(decoded->robot_hash == "robot");
  // Every field: encoding the decoded request gives the same message.
  v1::PlanRequest again;
  rpc::PlanRequestToProto(d, &*decoded->scene, decoded->model_hash, decoded->robot_hash, &again);
  std::string a, b;
  RC_ASSERT(proto.SerializeToString(&a));
  RC_ASSERT(again.SerializeToString(&b));
  RC_ASSERT(a == b);
}

// --- A batch verdict equals the single verdicts ----------------------------------------------

struct PickPlace {
  scene::Scenario scenario = testing::PickPlaceScenario();
  std::unique_ptr<model::RobotModel> robot = testing::PickPlaceRobot(scenario);
  std::unique_ptr<collision::FclCollisionChecker> checker;

  PickPlace() {
    absl::StatusOr<std::unique_ptr<collision::FclCollisionChecker>> c =
        collision::FclCollisionChecker::Create(*robot, scenario.scene);
    VRC_CHECK(c.ok()) << c.status();
    checker = *std::move(c);
  }
};

PickPlace& World() {
  static PickPlace* world = new PickPlace;
  return *world;
}

// A configuration within the limits: near A, near B (mostly free) or anywhere (often colliding).
Eigen::VectorXd Configuration(const model::RobotModel& robot) {
  const scene::Scenario& s = World().scenario;
  const int kind = *rc::gen::inRange(0, 3);
  Eigen::VectorXd q(robot.num_positions());
  for (int i = 0; i < robot.num_positions(); ++i) {
    const model::JointLimits& l = robot.limits()[static_cast<size_t>(i)];
    const double centre = kind == 0 ? s.q_start[i] : s.q_goal[i];
    q[i] = kind == 2 ? InRange(l.lower, l.upper)
                     : std::clamp(centre + InRange(-0.3, 0.3), l.lower, l.upper);
  }
  return q;
}

RC_GTEST_PROP(BatchVerdicts, EqualTheSingleVerdicts, ()) {
  PickPlace& w = World();
  const int columns = *rc::gen::inRange(1, 12);
  Eigen::MatrixXd batch(w.robot->num_positions(), columns);
  for (int c = 0; c < columns; ++c) batch.col(c) = Configuration(*w.robot);
  // The batch on one checker, the singles on a fresh clone (no shared history).
  std::unique_ptr<collision::FclCollisionChecker> single = w.checker->Clone();
  std::vector<bool> expected;
  for (int c = 0; c < columns; ++c) {
    absl::StatusOr<bool> free = single->IsConfigurationFree(batch.col(c));
    RC_ASSERT(free.ok());
    expected.push_back(*free);
  }
  int first_free = -1;
  for (int c = 0; c < columns && first_free < 0; ++c) {
    if (expected[static_cast<size_t>(c)]) first_free = c;
  }
  RC_CLASSIFY(first_free < 0, "none free");

  absl::StatusOr<std::vector<bool>> all = w.checker->AreConfigurationsFree(batch);
  RC_ASSERT(all.ok());
  RC_ASSERT(*all == expected);
  absl::StatusOr<int> first = w.checker->FirstFreeConfiguration(batch);
  RC_ASSERT(first.ok());
  RC_ASSERT(*first == first_free);

  // The expansion step: the first free column whose motion from q_from is free as well.
  const Eigen::VectorXd q_from = Configuration(*w.robot);
  const double max_step = InRange(0.05, 0.3);
  int expected_step = -1;
  std::vector<int> expected_blocked;
  for (int c = 0; c < columns && expected_step < 0; ++c) {
    if (!expected[static_cast<size_t>(c)]) continue;
    absl::StatusOr<bool> motion = single->IsMotionFree(q_from, batch.col(c), max_step);
    RC_ASSERT(motion.ok());
    if (*motion) {
      expected_step = c;
    } else {
      expected_blocked.push_back(c);
    }
  }
  std::vector<int> blocked;
  absl::StatusOr<int> step =
      w.checker->FirstFreeConfigurationWithMotion(q_from, batch, max_step, &blocked);
  RC_ASSERT(step.ok());
  RC_ASSERT(*step == expected_step);
  RC_ASSERT(blocked == expected_blocked);
}

// --- A refused trajectory sends no frame ----------------------------------------------------

// The machine box on the bundled arm's joints: the controller, the PowerCube DriveGroup on a
// virtual bus, simulated modules (homed, at 0), a FakeClock, and a count of the motion frames
// (SETMOVE to a module, STARTMOVE broadcasts) on the bus.
struct Box {
  FakeClock clock;
  canbus::VirtualBus bus;
  std::unique_ptr<drives::SimulatedArm> arm;
  std::unique_ptr<canbus::CanBus> host;
  std::unique_ptr<drives::PowerCubeGroup> group;
  std::unique_ptr<machine::MotionController> controller;
  machine::LeaseToken token;
  machine::MachineConfig config;
  std::atomic<int> motion_frames{0};
  int listener = -1;

  Box() {
    config.joints = machine::JointsFromModel(*World().robot);
    std::vector<drives::SimulatedPowerCubeConfig> modules(config.joints.size());
    std::vector<int> ids;
    for (size_t i = 0; i < modules.size(); ++i) {
      const model::JointLimits& l = config.joints[i].limits;
      modules[i].id = static_cast<int>(i) + 1;
      modules[i].limits = {l.lower, l.upper, l.max_velocity, l.max_acceleration};
      modules[i].homed = true;
      ids.push_back(modules[i].id);
    }
    arm = *drives::SimulatedArm::Create(bus, clock, modules);
    listener = bus.AddListener([this](const canbus::TimedFrame& f) {
      absl::StatusOr<drives::powercube::Request> r = drives::powercube::DecodeRequest(f.frame);
      if (r.ok() && (r->command == drives::powercube::Command::kSetMove ||
                     r->command == drives::powercube::Command::kStartMove)) {
        ++motion_frames;
      }
    });
    host = bus.Attach();
    drives::PowerCubeGroupOptions options;
    options.module_ids = ids;
    group = *drives::PowerCubeGroup::Create(*host, clock, options);
    controller = *machine::MotionController::Create(config, *group, clock);
    token = *controller->AcquireControl("property");
  }
  ~Box() { bus.RemoveListener(listener); }

  machine::MachineState Cycle() {
    const machine::CycleFeedback f = controller->RunCycle();
    clock.Advance(std::chrono::milliseconds(25));
    return f.state;
  }
};

// A trajectory sampled every cycle from q = offset: joint accelerations drawn within `scale` times
// their limits for half the points, then the same mirrored (so it ends at rest); velocities and
// accelerations stored as the finite differences the box computes.
interpolation::Trajectory RandomTrajectory(const machine::MachineConfig& config, double cycle_s,
                                           double scale, double offset) {
  const int n = static_cast<int>(config.joints.size());
  const int half = *rc::gen::inRange(1, 12);
  std::vector<Eigen::VectorXd> a;
  for (int k = 0; k < half; ++k) {
    Eigen::VectorXd ak(n);
    for (int j = 0; j < n; ++j) {
      const double limit = config.joints[static_cast<size_t>(j)].limits.max_acceleration * scale;
      ak[j] = *rc::gen::arbitrary<bool>() ? InRange(-limit, limit) : 0.0;
    }
    a.push_back(ak);
  }
  for (int k = half - 1; k >= 0; --k) a.push_back(-a[static_cast<size_t>(k)]);
  interpolation::Trajectory t;
  for (const machine::JointConfig& j : config.joints) t.joint_names.push_back(j.name);
  Eigen::VectorXd q = Eigen::VectorXd::Constant(n, offset), v = Eigen::VectorXd::Zero(n);
  t.points.push_back({0.0, q, v, Eigen::VectorXd::Zero(n)});
  for (size_t k = 0; k < a.size(); ++k) {
    const Eigen::VectorXd v_next = v + a[k] * cycle_s;
    const Eigen::VectorXd q_next = q + v_next * cycle_s;
    interpolation::TrajectoryPoint p;
    p.time_from_start_s = static_cast<double>(k + 1) * cycle_s;
    p.positions = q_next;
    p.velocities = (q_next - q) / cycle_s;
    p.accelerations = (p.velocities - v) / cycle_s;
    q = q_next;
    v = p.velocities;
    t.points.push_back(std::move(p));
  }
  return t;
}

// The box's per-cycle check over the points as it would command them (one per cycle, from rest,
// then held at the last point).
bool SetpointCheckPasses(const interpolation::Trajectory& t,
                         const std::vector<model::JointLimits>& limits, double cycle_s,
                         double tolerance) {
  const machine::StepCheckOptions options{cycle_s, tolerance};
  std::optional<machine::CommandHistory> history;
  std::vector<Eigen::VectorXd> setpoints;
  for (const interpolation::TrajectoryPoint& p : t.points) setpoints.push_back(p.positions);
  setpoints.push_back(t.points.back().positions);  // held after the end: back to rest
  for (const Eigen::VectorXd& q : setpoints) {
    if (!machine::CheckStep(q, history ? &*history : nullptr, limits, {}, options).ok()) {
      return false;
    }
    history = machine::Advance(history ? &*history : nullptr, q, cycle_s);
  }
  return true;
}

RC_GTEST_PROP(MachineBox, ARefusedTrajectorySendsNoMotionFrame, ()) {
  Box box;
  const double cycle_s = absl::ToDoubleSeconds(box.config.cycle_period);
  const double scale = *rc::gen::element(0.5, 0.98, 1.05, 1.5, 4.0);
  // Mostly from the measured position (0); sometimes beyond the start tolerance.
  const double offset = *rc::gen::element(0.0, 0.0, 0.0, 0.05);
  const interpolation::Trajectory t = RandomTrajectory(box.config, cycle_s, scale, offset);
  const bool check_passes =
      SetpointCheckPasses(t, box.controller->limits(), cycle_s, box.config.safety_tolerance);
  RC_CLASSIFY(check_passes, "setpoint check passes");
  // Idle cycles first: the modules answer, nothing moves.
  for (int i = 0; i < 3; ++i) box.Cycle();
  RC_ASSERT(box.motion_frames.load() == 0);
  const std::vector<double> before = box.arm->positions();

  const absl::Status s = box.controller->ExecuteTrajectory(box.token, t);
  RC_CLASSIFY(s.ok(), "accepted");
  if (!check_passes) RC_ASSERT(!s.ok());
  machine::MachineState state = machine::MachineState::kIdle;
  for (size_t i = 0; i < t.points.size() + 20; ++i) state = box.Cycle();
  if (!s.ok()) {
    RC_ASSERT(box.motion_frames.load() == 0);
    RC_ASSERT(box.arm->positions() == before);
  } else {
    RC_ASSERT(box.motion_frames.load() > 0);
    RC_ASSERT(state == machine::MachineState::kIdle);
  }
}

}  // namespace
}  // namespace vrc
