// The machine box's motion requests, converted and handled as MachineBoxServiceImpl does, in
// process: the trajectory of an ExecuteTrajectoryRequest (TrajectoryFromProto, then
// MotionController::ExecuteTrajectory), or the messages of a StreamSetpoints call (JointsFromProto,
// then OpenStream / PushSetpoint / CloseStream), followed by up to kMaxCycles cycles, on the
// bundled robot's joints over a FakeDriveGroup and a FakeClock (no bus, no network). The gRPC
// handlers themselves need a live call (their ServerWriter / ServerReaderWriter cannot be made
// without one), so the target calls the conversion and the controller they call.
//
// Invariant checked (abort): a refused trajectory sends no setpoint to the drives.
//
// Input: byte 0 even: the rest is an ExecuteTrajectoryRequest. Odd: the rest is a sequence of
// SetpointMessages, each preceded by its length (one byte) and followed by the cycles to run
// before the next (one byte, at most 7).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/common/clock.h"
#include "internal/machine/fake_drive_group.h"
#include "internal/machine/machine_config.h"
#include "internal/machine/motion_controller.h"
#include "internal/rpc/convert.h"
#include "internal/testing/test_robots.h"
#include "tests/fuzz/fuzz_util.h"
#include "vrc/v1/machinebox.pb.h"

namespace {

using vrc::machine::MotionController;

constexpr int kMaxCycles = 64;

const vrc::machine::MachineConfig& Config() {
  static const vrc::machine::MachineConfig* config = [] {
    const std::unique_ptr<vrc::model::RobotModel> robot =
        vrc::testing::PickPlaceRobot(vrc::testing::PickPlaceScenario());
    auto* c = new vrc::machine::MachineConfig;
    c->joints = vrc::machine::JointsFromModel(*robot);
    return c;
  }();
  return *config;
}

struct Box {
  vrc::FakeClock clock;
  std::unique_ptr<vrc::machine::testing::FakeDriveGroup> drives;
  std::unique_ptr<MotionController> controller;
  vrc::machine::LeaseToken token;

  Box() {
    std::vector<int> ids;
    std::vector<vrc::drives::ModuleLimits> limits;
    for (const vrc::machine::JointConfig& joint : Config().joints) {
      ids.push_back(static_cast<int>(ids.size()) + 1);
      limits.push_back({joint.limits.lower, joint.limits.upper, joint.limits.max_velocity,
                        joint.limits.max_acceleration});
    }
    drives = std::make_unique<vrc::machine::testing::FakeDriveGroup>(ids, limits, &clock);
    absl::StatusOr<std::unique_ptr<MotionController>> c =
        MotionController::Create(Config(), *drives, clock);
    if (!c.ok()) std::abort();
    controller = *std::move(c);
    absl::StatusOr<vrc::machine::LeaseToken> t = controller->AcquireControl("fuzz");
    if (!t.ok()) std::abort();
    token = *t;
  }
  ~Box() {
    controller->Shutdown();
    for (int i = 0; i < 1000 && controller->status().state != vrc::machine::MachineState::kShutdown;
         ++i) {
      Cycle();
    }
  }
  void Cycle() {
    (void)controller->RunCycle();
    clock.Advance(std::chrono::milliseconds(25));
  }
};

void Execute(const uint8_t* data, size_t size) {
  vrc::v1::ExecuteTrajectoryRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return;
  absl::StatusOr<vrc::interpolation::Trajectory> trajectory =
      vrc::rpc::TrajectoryFromProto(request.trajectory());
  vrc::fuzz::Report("TrajectoryFromProto", trajectory.status());
  if (!trajectory.ok()) return;
  Box box;
  const size_t sent_before = box.drives->sent().size();
  const absl::Status s = box.controller->ExecuteTrajectory(box.token, *std::move(trajectory));
  vrc::fuzz::Report("ExecuteTrajectory", s);
  for (int i = 0; i < kMaxCycles; ++i) box.Cycle();
  vrc::fuzz::Report(absl::StrCat("after ", kMaxCycles, " cycles: ",
                                 vrc::machine::MachineStateName(box.controller->status().state),
                                 ", setpoints sent ", box.drives->sent().size()),
                    absl::OkStatus());
  if (!s.ok() && box.drives->sent().size() != sent_before) {
    std::fprintf(stderr, "a refused trajectory (%s) sent %zu setpoints\n",
                 std::string(s.message()).c_str(), box.drives->sent().size() - sent_before);
    std::abort();
  }
}

void Stream(const uint8_t* data, size_t size) {
  Box box;
  if (!box.controller->OpenStream(box.token).ok()) std::abort();
  size_t at = 0;
  while (at < size) {
    const size_t length = data[at++];
    if (length > size - at) break;
    vrc::v1::SetpointMessage message;
    if (!message.ParseFromArray(data + at, static_cast<int>(length))) break;
    at += length;
    const int cycles = at < size ? data[at++] & 0x07 : 0;
    absl::StatusOr<Eigen::VectorXd> q =
        vrc::rpc::JointsFromProto(message.positions().values(), -1, "setpoint positions");
    if (q.ok()) {
      absl::StatusOr<vrc::machine::PushOutcome> pushed = box.controller->PushSetpoint(
          box.token, message.sequence(),
          absl::Span<const double>(q->data(), static_cast<size_t>(q->size())), box.clock.Now());
      vrc::fuzz::Report("PushSetpoint", pushed.status());
    }
    for (int i = 0; i < cycles; ++i) box.Cycle();
  }
  (void)box.controller->CloseStream(box.token);
  for (int i = 0; i < kMaxCycles; ++i) box.Cycle();
  vrc::fuzz::Report(
      absl::StrCat(
          "after the stream: ", vrc::machine::MachineStateName(box.controller->status().state), " ",
          box.controller->status().fault_reason, ", setpoints sent ", box.drives->sent().size()),
      absl::OkStatus());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  if ((data[0] & 1) == 0) {
    Execute(data + 1, size - 1);
  } else {
    Stream(data + 1, size - 1);
  }
  return 0;
}
