// Simulated PowerCube modules on the virtual CAN bus, for tests and the demo: each module is a
// VirtualBus listener that decodes the frames sent to it (powercube_protocol.h) and answers with
// VirtualBus::Inject, synchronously in the sender's thread, as the real module answers.
//
// The model:
//  - Time comes from the injected vrc::Clock. The module integrates its motion lazily (1 ms
//    substeps) up to clock->Now() whenever a frame arrives or its state is read.
//  - FSTEP [position, time_ms]: libm5api's moveStep(pos, time), the module is at the position
//    when time_ms is over. It moves there at the constant velocity (position - actual) / time,
//    taking the change from its present velocity at the step's start when the change is at most
//    max_acceleration * time (that acceleration over the step: what a host's finite differences
//    of setpoints at the cycle check) and the velocity at most max_velocity: a host's steps
//    within those limits are followed exactly, every step ending on its target. A step beyond
//    them (a velocity jump, a module that lags) is ramped at max_acceleration to the constant
//    velocity that still arrives on time, re-planned every substep, bounded by max_velocity;
//    when even that cannot arrive it lags, and catches up after the step time, decelerating so
//    as to stop on the target (as it also does at the end of a step no next one follows). A
//    step whose average velocity from the last commanded position exceeds
//    max_velocity, or whose target is outside [min_position, max_position], is over a limit: the
//    module goes into FAULT instead (ERROR + TOW_ERROR "following error", or ERROR + BEYOND_SOFT
//    "position limit").
//  - With the SYNC_MOTION config bit (SimulatedPowerCubeConfig::sync_motion, or a SETPARAM of
//    the config word) a step is buffered (the last one wins) until the STARTMOVE broadcast.
//  - Watchdog: armed by the first WATCHDOG broadcast (as on the real modules); once armed, a gap
//    of `watchdog_timeout` without one puts the module in FAULT (ERROR + COMM_ERROR, "watchdog
//    timeout") at that instant. RESET restarts the watchdog period.
//  - FAULT stops the module at once and reports HALT too; HALT (to the module or broadcast)
//    stops it at once without a fault. Halted or in fault, it ignores HOME and motion commands
//    until RESET (which clears both; the module stays where it is).
//  - HOME moves it to 0 at `home_velocity` (acceleration bounded) and then sets homed.
//  - Answers: GETPARAM of actual position/velocity/state/config, the four limits, the version
//    and FPOSSTATEDIO; SETPARAM of the config word and the four limits is acknowledged
//    [0x08, param]; SETMOVE FSTEP [0x0B, 0x06]; FSTEP_EXT with the extended answer; RESET, HOME,
//    HALT sent to the module [cmd]. Broadcasts are not answered. Anything else (other motion
//    types, unknown parameters, invalid SETPARAM values) is ignored and counted.
//
// Thread-safety: every method is safe from any thread (a mutex guards the module; the bus calls
// the listener from the sender's thread while a test may read the state from another).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "absl/types/span.h"
#include "internal/canbus/virtual_bus.h"
#include "internal/common/clock.h"
#include "internal/common/mutex.h"
#include "internal/drives/drive_group.h"

namespace vrc::drives {

struct SimulatedPowerCubeConfig {
  int id = 1;  // 1..31
  // Units of the module (rad, rad/s, rad/s^2 for a rotary one).
  ModuleLimits limits{-3.14159265358979, 3.14159265358979, 1.5, 6.0};
  absl::Duration watchdog_timeout = absl::Milliseconds(100);
  double initial_position = 0;  // within the limits
  double home_velocity = 0;     // 0: half of max_velocity
  bool sync_motion = false;     // initial SYNC_MOTION config bit
  bool homed = false;           // initially homed (an absolute encoder)
};

class SimulatedPowerCube {
 public:
  // Attaches a module to `bus` as a listener; the bus and the clock must outlive it.
  // INVALID_ARGUMENT naming the bad field: id outside 1..31, non-finite or inverted limits,
  // max velocity/acceleration <= 0, initial position outside the limits, home velocity < 0,
  // watchdog timeout <= 0.
  static absl::StatusOr<std::unique_ptr<SimulatedPowerCube>> Create(
      canbus::VirtualBus& bus, vrc::Clock& clock, SimulatedPowerCubeConfig config);
  ~SimulatedPowerCube();  // detaches from the bus
  SimulatedPowerCube(const SimulatedPowerCube&) = delete;
  SimulatedPowerCube& operator=(const SimulatedPowerCube&) = delete;

  int id() const { return id_; }

  // The state at clock->Now() (integrating up to it first).
  double position() ABSL_LOCKS_EXCLUDED(mu_);
  double velocity() ABSL_LOCKS_EXCLUDED(mu_);
  double commanded_position() ABSL_LOCKS_EXCLUDED(mu_);  // the last step's (or homing's) target
  bool homed() ABSL_LOCKS_EXCLUDED(mu_);
  bool halted() ABSL_LOCKS_EXCLUDED(mu_);  // by HALT or by a fault
  bool fault() ABSL_LOCKS_EXCLUDED(mu_);
  std::string fault_reason()
      ABSL_LOCKS_EXCLUDED(mu_);                    // "" without a fault; e.g. "watchdog timeout"
  uint32_t state_word() ABSL_LOCKS_EXCLUDED(mu_);  // the PARID_ACT_STATE word it answers
  bool sync_motion() ABSL_LOCKS_EXCLUDED(mu_);
  bool watchdog_armed() ABSL_LOCKS_EXCLUDED(mu_);
  ModuleLimits limits() ABSL_LOCKS_EXCLUDED(mu_);

  uint64_t frames_handled()
      ABSL_LOCKS_EXCLUDED(mu_);  // frames for this module (or broadcasts) it acted on
  uint64_t frames_ignored()
      ABSL_LOCKS_EXCLUDED(mu_);  // frames for it that it could not act on (see the header)

  // A disconnected module receives nothing (its cable is out): it neither acts nor answers,
  // and its watchdog keeps running. Connected by default.
  void SetConnected(bool connected) ABSL_LOCKS_EXCLUDED(mu_);

 private:
  SimulatedPowerCube(canbus::VirtualBus& bus, vrc::Clock& clock, SimulatedPowerCubeConfig config);

  enum class Mode { kIdle, kStep, kHoming };
  struct BufferedStep {
    double target = 0;
    absl::Duration time;
  };

  void OnFrame(const canbus::TimedFrame& frame) ABSL_LOCKS_EXCLUDED(mu_);
  // Handles one decoded request; returns the answer to inject, if any (a request has at most
  // one; no container, so that a simulated cycle allocates nothing).
  std::optional<canbus::CanFrame> Handle(const canbus::CanFrame& frame, MonoTime now)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void Advance(MonoTime now) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void Integrate(double h) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void EnterFault(uint32_t bits, std::string reason) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void StopHere() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void StartHoming() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void Reset(MonoTime now) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Checks a step against the limits (faulting when over one); true when it may start.
  bool AcceptStep(double target, absl::Duration time) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void StartStep(double target, absl::Duration time, MonoTime now)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  uint32_t StateWord() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  canbus::VirtualBus& bus_;
  vrc::Clock& clock_;
  const int id_;
  const absl::Duration watchdog_timeout_;
  const double home_velocity_;
  int listener_id_ = 0;

  // The private helpers above run with mu_ held; every field below is guarded by it.
  Mutex mu_;
  ModuleLimits limits_ ABSL_GUARDED_BY(mu_);
  MonoTime t_ ABSL_GUARDED_BY(mu_);  // the time the state is integrated to
  double position_ ABSL_GUARDED_BY(mu_) = 0;
  double velocity_ ABSL_GUARDED_BY(mu_) = 0;
  Mode mode_ ABSL_GUARDED_BY(mu_) = Mode::kIdle;
  double target_ ABSL_GUARDED_BY(mu_) = 0;  // of the step or homing in progress
  MonoTime step_end_ ABSL_GUARDED_BY(mu_);
  double velocity_limit_ ABSL_GUARDED_BY(mu_) = 0;
  // The step in progress runs at its constant velocity.
  bool step_at_once_ ABSL_GUARDED_BY(mu_) = false;
  double setpoint_ ABSL_GUARDED_BY(mu_) = 0;  // the last commanded position
  std::optional<BufferedStep> buffered_ ABSL_GUARDED_BY(mu_);
  bool homed_ ABSL_GUARDED_BY(mu_) = false;
  bool halted_ ABSL_GUARDED_BY(mu_) = false;
  uint32_t fault_bits_ ABSL_GUARDED_BY(mu_) = 0;  // 0: no fault
  std::string fault_reason_ ABSL_GUARDED_BY(mu_);
  uint32_t config_ ABSL_GUARDED_BY(mu_) = 0;
  bool watchdog_armed_ ABSL_GUARDED_BY(mu_) = false;
  MonoTime last_watchdog_ ABSL_GUARDED_BY(mu_);
  bool connected_ ABSL_GUARDED_BY(mu_) = true;
  uint64_t frames_handled_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t frames_ignored_ ABSL_GUARDED_BY(mu_) = 0;
};

// N simulated modules, ids 1..N, on one bus: the arm a test or the demo puts behind the box.
class SimulatedArm {
 public:
  // Every module gets `common` with its id set to 1..num_modules. INVALID_ARGUMENT for
  // num_modules outside 1..31 (naming it) or a bad config (as SimulatedPowerCube::Create).
  static absl::StatusOr<std::unique_ptr<SimulatedArm>> Create(canbus::VirtualBus& bus,
                                                              vrc::Clock& clock, int num_modules,
                                                              SimulatedPowerCubeConfig common = {});
  // One config per module (ids as given, distinct).
  static absl::StatusOr<std::unique_ptr<SimulatedArm>> Create(
      canbus::VirtualBus& bus, vrc::Clock& clock, std::vector<SimulatedPowerCubeConfig> configs);

  int num_modules() const { return static_cast<int>(modules_.size()); }
  std::vector<int> module_ids() const;
  // The module with bus id `id`; aborts (VRC_CHECK) when there is none (a test's mistake).
  SimulatedPowerCube& module(int id);

  std::vector<double> positions();  // in module order
  double position(int id) { return module(id).position(); }
  bool fault(int id) { return module(id).fault(); }
  std::string fault_reason(int id) { return module(id).fault_reason(); }
  uint64_t frames_handled(int id) { return module(id).frames_handled(); }

 private:
  SimulatedArm() = default;
  std::vector<std::unique_ptr<SimulatedPowerCube>> modules_;
};

// The simulated arm behind `machinebox --can virtual`: one joint of the robot as the box maps it
// to its module (module position = sign * joint position + offset, machine_config.h).
struct SimulatedJoint {
  int module_id = 1;  // 1..31
  double offset = 0;  // module units
  double sign = 1;    // 1 or -1
  // The robot's limits of the joint, in the joint frame (the same fields as a module's).
  ModuleLimits joint_limits;
  // Where the joint stands at start (joint frame); none: 0 when that is within the limits,
  // otherwise the middle of the range.
  std::optional<double> initial_position;
};

// The simulated modules' velocity and acceleration limits as a factor of the robot's.
inline constexpr double kSimulatedDriveHeadroom = 1.2;

// One homed module config per joint: the joint's position limits mapped to the module frame,
// its velocity and acceleration limits times kSimulatedDriveHeadroom, its initial position.
std::vector<SimulatedPowerCubeConfig> SimulatedArmModules(absl::Span<const SimulatedJoint> joints);

}  // namespace vrc::drives
