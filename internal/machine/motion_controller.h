// The machine box's motion controller: plays trajectories or a live stream of setpoints to the
// drives, one setpoint per interpolation cycle, and keeps the arm safe when anything goes wrong.
//
// Each cycle (RunCycle, at clock.Now()):
//   1. picks the next setpoint: trajectory playback under a time scaling (pause, stop and speed
//      override ramp it within the acceleration limits; TrajectoryPlayer), the stream's setpoint
//      for this cycle, or braking (a stop during a stream, or a stream slot whose setpoint is
//      missing while the arm moves); none when idle, faulted, or at rest in a missing slot;
//   2. SAFETY-checks it (CheckStep: DOF count, finite, positions within the limits, the finite-
//      difference velocity and acceleration against the setpoints sent before, with
//      config.safety_tolerance); a failure sends nothing, halts and enters FAULT;
//   3. sends it (DriveGroup::SendSetpoints, module frame, step = the cycle period);
//   4. DriveGroup::RefreshWatchdog (every cycle, idle and FAULT included);
//   5. RequestState + CollectState (timeout: state_timeout_fraction of the cycle) and updates the
//      measured positions, the following error and the fault state: a module reporting a fault
//      or halted, a module silent for silent_cycles cycles, bus errors for bus_error_cycles
//      cycles, a following error over max_following_error, each halt all modules (DriveGroup::
//      Halt) and enter FAULT naming the module/joint;
//   6. reports the cycle's feedback to the observers.
// In FAULT nothing moves until Reset (which runs DriveGroup::Reset in the next cycle).
// The first setpoint of a motion (a trajectory's first point, a stream's first setpoint) is
// checked for its position only: its step from the held position is at most start_tolerance and
// is left to the drives; velocities and accelerations are checked from the second one on, from
// rest.
//
// Homing is not the controller's business: the daemon homes the modules (DriveGroup::Home)
// before Create, and ModuleState::homed is not checked.
//
// Units: joint frame (rad or m, see machine_config.h) everywhere in this API; the controller maps
// to the module frame only for the drives.
//
// Control: the commands that move the arm or clear faults need the LeaseToken of the one
// controlling client (AcquireControl); others get FAILED_PRECONDITION "machine box is controlled
// by '<client>'". Stop needs no lease: any client may stop the arm.
//
// Streams: OpenStream, then PushSetpoint(sequence, positions, client send time). Sequence
// numbers are cycle slots: the first setpoint is played in the first cycle after it arrived, and
// setpoint first + n in the n-th cycle after that. A client queues setpoints ahead (up to
// max_stream_queue) to ride out its own jitter. A cycle whose setpoint has not arrived (late or
// not sent yet) is a stall, and that slot is over. The controller bridges it: while the arm moves
// it sends one BrakeStep (setpoint_check.h) - braking along the current direction in joint space,
// the most constrained joint decelerating at its max_acceleration - so the commanded motion never
// stops instantaneously; at rest nothing is sent (the drives hold the last setpoint). A setpoint
// that arrives after its slot is late: counted, reported by PushSetpoint (kLate), not played.
// Resuming after a gap: the next setpoint is checked against the BRAKED state (its position and
// velocity after the bridged slots), not against the setpoints the client sent, so the stream
// continues only if that setpoint is reachable from there within the velocity and acceleration
// limits. A client that just carries on along its original path after a missed slot is
// generally not (at constant velocity the binding joint needs 2 x max_acceleration to rejoin);
// it must re-plan from the braked state (status().setpoint, CycleFeedback::setpoint) or, better,
// send ahead so that no slot is missed. When the braked state is known at PushSetpoint (the
// setpoint is for the next slot and nothing is queued), an unreachable setpoint is refused there
// (INVALID_ARGUMENT "setpoint 7: joint 'a1' acceleration ... (velocity 0.13 -> 0.35)"), the slot
// is bridged and the stream goes on; one queued before the gap showed is refused by the cycle's
// safety check: HALT, FAULT "safety check refused the stream setpoint 7: joint 'a1' acceleration
// ...". More than stall_cycles consecutive stalls (while the stream is not closed) trip the
// stream watchdog: HALT, FAULT "setpoint stream stalled for 5 cycles: no setpoint for more than
// the stall limit of 4 cycles, the watchdog halted the arm" (the bridged slots before it are
// sent). CancelStream (the client vanished) after the stream started moving does the
// same. CloseStream finishes a stream: its queued setpoints play (gaps among them are bridged as
// above, without the watchdog), then (braking to rest if the last ones were still moving) the
// box is idle.
//
// Timing: RunCycle is the cycle body; the caller provides the schedule. Start() runs it on a
// CycleThread (absolute-time schedule via Clock::SleepUntil, missed cycles counted); tests call
// RunCycle directly on a FakeClock, advancing it by the period between calls. A missed cycle
// delays playback by one cycle (the trajectory time advances per cycle run, not per slot).
//
// Thread-safety: the commands, status(), stats() and the observer registration may be called
// from any thread at any time, also while a cycle runs; they never touch the drives (the cycle
// does). RunCycle must not run concurrently with itself (VRC_CHECK). Observer callbacks run on
// the thread running RunCycle, never while the controller's own lock is held, so they may call
// commands and status(); they must not add or remove observers.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"
#include "internal/common/clock.h"
#include "internal/common/mutex.h"
#include "internal/drives/drive_group.h"
#include "internal/interpolation/trajectory.h"
#include "internal/machine/control_lease.h"
#include "internal/machine/cycle_thread.h"
#include "internal/machine/drive_supervisor.h"
#include "internal/machine/machine_config.h"
#include "internal/machine/setpoint_check.h"
#include "internal/machine/setpoint_stream.h"
#include "internal/machine/trajectory_player.h"

namespace vrc::machine {

enum class MachineState {
  kIdle,        // holding the last setpoint; nothing is sent
  kTrajectory,  // playing a trajectory (also while paused: time scale 0)
  kStream,      // a stream is open (it may not have started yet)
  kStopping,    // a controlled stop: time-scale ramp to 0, or braking a stream, then kIdle
  kFault,       // drives halted; refuses motion until Reset
  kShutdown,    // Shutdown finished: the drives are halted and the cycle does nothing more
};

// "IDLE", "TRAJECTORY", "STREAM", "STOPPING", "FAULT", "SHUTDOWN".
const char* MachineStateName(MachineState state);

// One cycle as the observers see it. Vectors are in the joint frame, one entry per joint.
struct CycleFeedback {
  int64_t cycle = 0;                         // 0-based count of cycles run
  MonoTime time{};                           // clock.Now() at the start of the cycle
  MachineState state = MachineState::kIdle;  // after the cycle
  std::string fault_reason;                  // when state is kFault
  bool setpoint_sent = false;
  std::vector<double> setpoint;  // sent this cycle, or the last one sent (held)
  std::vector<double> measured;  // latest measured positions
  // setpoint of the previous cycle (which the drives should have reached by now) - measured.
  std::vector<double> following_error;
  std::vector<bool> answered;  // per joint: its module answered this cycle
  bool paused = false;         // a paused trajectory (scale 0 and pause requested)
  double time_scale = 0;       // playback scaling of the trajectory, 0..1
  double speed_override_percent = 100;
  double trajectory_time_s = 0;  // trajectory time of the setpoint (kTrajectory, kStopping)
  double trajectory_end_s = 0;
  int64_t stream_sequence = -1;  // sequence played this cycle, or -1
  int stream_queue = 0;          // stream setpoints waiting
};

// Counters for metrics; monotonic since Create.
struct MachineStats {
  int64_t cycles = 0;         // RunCycle calls that ran a cycle
  int64_t missed_cycles = 0;  // schedule slots skipped after overruns (RecordCycleTiming)
  Nanos max_jitter{0};
  int64_t setpoints_sent = 0;   // successful SendSetpoints
  int64_t send_errors = 0;      // SendSetpoints errors
  int64_t watchdog_errors = 0;  // RefreshWatchdog errors
  int64_t state_errors = 0;     // RequestState / CollectState errors
  int64_t halt_errors = 0;      // Halt errors
  int64_t silent_answers = 0;   // module-cycles without a state answer
  int64_t halts = 0;            // Halt commands sent
  int64_t resets = 0;           // DriveGroup::Reset calls
  int64_t reset_errors = 0;
  int64_t faults = 0;             // entries into kFault
  int64_t watchdog_trips = 0;     // stream stalls and mid-stream disconnects (also in faults)
  int64_t safety_violations = 0;  // setpoints refused by the per-cycle check (also in faults)
  int64_t trajectories_accepted = 0;
  int64_t trajectories_refused = 0;
  int64_t trajectories_completed = 0;
  int64_t streams_opened = 0;
  int64_t stream_setpoints_received = 0;  // queued or late
  int64_t stream_setpoints_played = 0;
  int64_t late_setpoints = 0;
  int64_t stream_stall_cycles = 0;
};

// Latency of one stream setpoint, reported when its frames were sent.
struct SetpointLatency {
  int64_t sequence = 0;
  Nanos transport{0};  // client send time -> PushSetpoint (negative: the clocks disagree)
  Nanos queueing{0};   // PushSetpoint -> SendSetpoints returned for it
};

// Everything an RPC status call reports. Vectors in the joint frame.
struct MachineStatus {
  MachineState state = MachineState::kIdle;
  std::string fault_reason;
  std::optional<std::string> controlled_by;  // the lease holder
  int64_t cycle = 0;                         // cycles run so far
  std::vector<double> measured;
  std::vector<double> setpoint;  // last sent (or the measured start position)
  bool paused = false;
  double time_scale = 0;
  double speed_override_percent = 100;
  bool stream_open = false;
  int stream_queue = 0;
};

class MachineObserver {
 public:
  virtual ~MachineObserver() = default;
  // Every cycle, after the drives were read.
  virtual void OnCycle(const CycleFeedback& /*feedback*/) {}
  // Every state change, in order, with the reason (the fault reason for kFault).
  virtual void OnStateChange(MachineState /*from*/, MachineState /*to*/,
                             const std::string& /*reason*/) {}
  // Each cycle's schedule timing (from RecordCycleTiming), for period and jitter histograms.
  virtual void OnCycleTiming(const CycleTiming& /*timing*/) {}
  // Each stream setpoint sent.
  virtual void OnSetpointLatency(const SetpointLatency& /*latency*/) {}
};

class MotionController {
 public:
  // Validates the config (ValidateMachineConfig, CheckConfigMatchesDrives), reads the modules'
  // limits (Discover) and intersects them with the configured ones (EffectiveLimits), and reads
  // the initial state (RequestState + CollectState); a module that is in fault or halted makes
  // the controller start in kFault ("module 3 (joint 'a3') reports a fault: ...; Reset first").
  // Errors: INVALID_ARGUMENT (config), the Discover error (UNAVAILABLE naming silent modules),
  // FAILED_PRECONDITION (limits), UNAVAILABLE naming the modules that gave no initial state, bus
  // errors. `drives` and `clock` must outlive the controller; the controller owns the drives from
  // now on (the caller must not use them concurrently).
  static absl::StatusOr<std::unique_ptr<MotionController>> Create(MachineConfig config,
                                                                  drives::DriveGroup& drives,
                                                                  Clock& clock);
  // Shutdown() when the cycle thread runs.
  ~MotionController();
  MotionController(const MotionController&) = delete;
  MotionController& operator=(const MotionController&) = delete;

  // --- The cycle -----------------------------------------------------------------------------

  // One cycle at clock.Now() (see the top of this file); returns its feedback (also given to
  // the observers), which stays valid until the next RunCycle. In kShutdown it does nothing and
  // returns the last feedback. In steady state (idle, playing a trajectory, playing a stream) a
  // cycle allocates nothing: its plan, drive I/O, module states and feedback live in buffers
  // sized at Create, and a drive group, bus and observers that do not allocate keep it so (the
  // PowerCube group on the virtual bus with simulated modules, MachineMetrics;
  // machine_alloc_test counts). A state change allocates its reason; a fault its message.
  const CycleFeedback& RunCycle() ABSL_LOCKS_EXCLUDED(mu_, observers_mu_);

  // Records the schedule's timing of a cycle (missed slots, jitter) in the stats and passes it to
  // the observers; Start()'s cycle thread calls it before each RunCycle.
  void RecordCycleTiming(const CycleTiming& timing) ABSL_LOCKS_EXCLUDED(mu_, observers_mu_);

  // Runs RunCycle on a CycleThread at config.cycle_period. FAILED_PRECONDITION when already
  // started or shut down.
  absl::Status Start() ABSL_LOCKS_EXCLUDED(thread_mu_, mu_);
  // The cycle thread's stats (cycles, misses, how Start() scheduled it); all empty before Start().
  CycleThreadStats cycle_thread_stats() const ABSL_LOCKS_EXCLUDED(thread_mu_);

  // Controlled shutdown: refuses new commands ("machine box is shutting down"), stops any motion
  // as Stop() does, halts the drives, and ends in kShutdown; with the cycle thread running, waits
  // for it to finish that and exit. Without it, the caller keeps calling RunCycle until the state
  // is kShutdown. Idempotent. Not from an observer callback (it waits for the cycle thread).
  void Shutdown() ABSL_LOCKS_EXCLUDED(thread_mu_, mu_);

  // --- Control lease -------------------------------------------------------------------------

  // See ControlLease: FAILED_PRECONDITION "machine box is controlled by '<client>'" while another
  // client holds control; INVALID_ARGUMENT for an empty name.
  absl::StatusOr<LeaseToken> AcquireControl(absl::string_view client) ABSL_LOCKS_EXCLUDED(mu_);
  absl::Status ReleaseControl(const LeaseToken& token) ABSL_LOCKS_EXCLUDED(mu_);

  // --- Commands (thread-safe; their effect starts with the next cycle) -----------------------

  // Plays `trajectory` (joint frame; joint_names empty or the configured names in order). Checked
  // ENTIRELY first (ValidateForPlayback against the effective limits at this cycle: point index,
  // joint and value in the message) and refused with INVALID_ARGUMENT; FAILED_PRECONDITION for
  // the lease, a box that is not idle ("machine box is busy: TRAJECTORY", or in FAULT with its
  // reason), or a first point further than start_tolerance from the measured position ("joint
  // 'a2': trajectory starts at 0.3 but the measured position is 0.1 (start tolerance 0.005)").
  // Nothing moves when refused. The playback speed is the current speed override.
  absl::Status ExecuteTrajectory(const LeaseToken& token, interpolation::Trajectory trajectory)
      ABSL_LOCKS_EXCLUDED(mu_);

  // The refusals of ExecuteTrajectory and OpenStream that do not depend on the trajectory or the
  // setpoints, for the RPC layer to give before it reads a request that may be megabytes: another
  // client holds control, the box is shutting down, or it is not idle (in FAULT, busy), each with
  // the command's own FAILED_PRECONDITION message. `client` is the caller as far as it is known
  // before its request is read (empty: not known; then control is judged only when the box is
  // not idle, when no one's trajectory would be accepted). OK does not promise acceptance.
  absl::Status PrecheckMotion(absl::string_view client) const ABSL_LOCKS_EXCLUDED(mu_);

  // Opens a setpoint stream (state kStream). FAILED_PRECONDITION for the lease or a box that is
  // not idle.
  absl::Status OpenStream(const LeaseToken& token) ABSL_LOCKS_EXCLUDED(mu_);

  // Queues the setpoint for slot `sequence` (see the top of this file). `client_send_time` is on
  // this controller's clock (the RPC layer maps the client's clock onto it) and only feeds the
  // transport latency. Errors, each leaving the stream as it was: FAILED_PRECONDITION (lease, no
  // open stream, stream closed; the first setpoint further than start_tolerance from the measured
  // position); INVALID_ARGUMENT for a sequence not after the last one received ("setpoint
  // sequence 7 is a duplicate", "setpoint sequence 5 is not after 7"), a wrong joint count, a
  // non-finite value or a position outside the limits, or (for a setpoint whose predecessor slot
  // is queued, or was just played or braked through) a velocity or acceleration over the limits
  // ("setpoint 8: joint 'a1' velocity ...");
  // RESOURCE_EXHAUSTED when max_stream_queue setpoints wait. kLate when its slot is over.
  absl::StatusOr<PushOutcome> PushSetpoint(const LeaseToken& token, int64_t sequence,
                                           absl::Span<const double> positions,
                                           MonoTime client_send_time) ABSL_LOCKS_EXCLUDED(mu_);

  // No more setpoints will come: the queued ones play, then the stream ends (braking to rest if
  // it was still moving). FAILED_PRECONDITION for the lease or no open stream.
  absl::Status CloseStream(const LeaseToken& token) ABSL_LOCKS_EXCLUDED(mu_);

  // The client went away (the RPC stream broke). Before the stream started moving it just ends;
  // mid-stream the drives are halted and the box enters FAULT "setpoint stream of '<client>'
  // cancelled mid-stream". FAILED_PRECONDITION for the lease or no open stream.
  absl::Status CancelStream(const LeaseToken& token) ABSL_LOCKS_EXCLUDED(mu_);

  // Controlled halt, from any client (no lease needed): a trajectory slows along its path to
  // rest (time-scale ramp within the acceleration limits), a stream is closed and the arm brakes
  // along its last direction (BrakeStep); then kIdle. Not at rest after max_stop_duration: HALT
  // and FAULT. A no-op when idle or faulted.
  absl::Status Stop() ABSL_LOCKS_EXCLUDED(mu_);

  // Ramp the trajectory's time scale to 0 and hold there / back to the speed override.
  // FAILED_PRECONDITION for the lease or when no trajectory plays (streams are paced by their
  // client). Both are idempotent.
  absl::Status Pause(const LeaseToken& token) ABSL_LOCKS_EXCLUDED(mu_);
  absl::Status Resume(const LeaseToken& token) ABSL_LOCKS_EXCLUDED(mu_);

  // Trajectory playback speed in percent of the planned speed, [0, 100] (INVALID_ARGUMENT naming
  // the value otherwise); a playing trajectory ramps to it within the acceleration limits.
  // FAILED_PRECONDITION for the lease.
  absl::Status SetSpeedOverride(const LeaseToken& token, double percent) ABSL_LOCKS_EXCLUDED(mu_);

  // Clears a fault: the next cycle runs DriveGroup::Reset and, when every module then reports
  // neither fault nor halt, the box is idle; otherwise it stays in FAULT with the reason ("reset
  // failed: ..."). The result shows in the feedback / status. FAILED_PRECONDITION for the lease or
  // when not in FAULT.
  absl::Status Reset(const LeaseToken& token) ABSL_LOCKS_EXCLUDED(mu_);

  // --- Observation ---------------------------------------------------------------------------

  MachineStatus status() const ABSL_LOCKS_EXCLUDED(mu_);
  MachineStats stats() const ABSL_LOCKS_EXCLUDED(mu_);
  // `observer` must stay valid until RemoveObserver returns; after that it is not called again.
  void AddObserver(MachineObserver* observer) ABSL_LOCKS_EXCLUDED(observers_mu_);
  void RemoveObserver(MachineObserver* observer) ABSL_LOCKS_EXCLUDED(observers_mu_);

  const MachineConfig& config() const { return config_; }
  // The limits enforced (configured intersected with the modules'), joint frame.
  const std::vector<model::JointLimits>& limits() const { return limits_; }
  const std::vector<std::string>& joint_names() const { return joint_names_; }

 private:
  struct PendingEvent {
    MachineState from;
    MachineState to;
    std::string reason;
  };
  // What the first part of a cycle decided for the drives. One is kept across cycles (plan_),
  // so that its setpoint's storage is reused.
  struct CyclePlan {
    // What produced the setpoint, for the safety check's message (SetpointWhat).
    enum class Source { kNone, kTrajectory, kStopRamp, kStreamBraking, kStream };
    bool reset = false;
    bool has_setpoint = false;
    Eigen::VectorXd setpoint;  // joint frame, when has_setpoint
    bool first = false;        // the first setpoint of a motion: checked for its position only
    Source source = Source::kNone;
    double source_time_s = 0;  // kTrajectory, kStopRamp: the player's time of the setpoint
    std::optional<PlayedSetpoint> stream_setpoint;
    std::optional<int64_t> stream_slot;  // the stream slot this cycle serves (played or bridged)
    int64_t stream_generation = 0;       // of the stream that slot belongs to
    bool halt = false;
  };
  // What the drives answered to a plan (kept across cycles: io_).
  struct DriveIo {
    absl::Status reset;  // OK when no reset was planned
    absl::Status send;   // OK when no setpoint was planned
    MonoTime sent_at{};  // when SendSetpoints returned
    absl::Status watchdog;
    absl::Status states;  // OK: module_states_ holds the answers
  };
  // What a cycle leaves to do after the lock is released (kept across cycles: outcome_).
  struct CycleOutcome {
    std::vector<PendingEvent> events;
    std::vector<SetpointLatency> latencies;
    bool halt = false;
  };

  MotionController(MachineConfig config, drives::DriveGroup& drives, Clock& clock,
                   std::vector<model::JointLimits> limits);

  absl::Status CheckLeaseLocked(const LeaseToken& token) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  absl::Status CheckCommandsAcceptedLocked() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  absl::Status CheckIdleLocked() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void SetStateLocked(MachineState to, const std::string& reason)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void EnterFaultLocked(const std::string& reason) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void BeginStopLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  // The cycle's three parts: plan (under the lock), drive I/O (without it: commands go on while
  // the bus is busy), apply the outcome (under the lock). They fill plan_, io_, outcome_ and
  // feedback_.
  void PlanCycleLocked(MonoTime now) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void RunDrives() ABSL_LOCKS_EXCLUDED(mu_);
  void ApplyOutcomeLocked(MonoTime now) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // "trajectory (t=0.1250 s)", "stream setpoint 7", ...: built only for a refusal's message.
  std::string SetpointWhat(const CyclePlan& plan) const;

  void PlanSetpointLocked(MonoTime now, CyclePlan* plan) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void PlanStreamLocked(MonoTime now, CyclePlan* plan) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Applies the safety check to plan->setpoint; on failure clears it and faults.
  void SafetyCheckLocked(CyclePlan* plan) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // The setpoint's send: the commanded motion advances, or a send error faults (and is the
  // cycle's bus error). True when a setpoint went out.
  bool ApplySendLocked(const CyclePlan& plan, const DriveIo& io,
                       std::optional<std::string>* bus_error,
                       std::vector<SetpointLatency>* latencies) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // The state answers (ProcessStatesLocked); false, setting the bus error, when there are none.
  bool ApplyStatesLocked(const absl::Status& collected,
                         const std::vector<drives::ModuleState>& states,
                         std::optional<std::string>* bus_error) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // A reset's verdict: back to kIdle, or FAULT with the reason it failed.
  void ApplyResetLocked(const absl::Status& reset, const std::vector<drives::ModuleState>* states)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Completion of a trajectory or stop ramp, the held position in FAULT, a pending shutdown.
  void FinishMotionLocked(bool sent) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Updates measured positions, following error and silence counts, and faults on a module
  // fault, halt or silence or a following error. False when `states` has the wrong size.
  bool ProcessStatesLocked(const std::vector<drives::ModuleState>& states)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void Halt() ABSL_LOCKS_EXCLUDED(mu_);
  const std::string& ModuleLabel(int module_index) const;
  // Joint frame -> module frame, into `out` (of the module count: no allocation).
  void ToModule(const Eigen::VectorXd& q, std::vector<double>* out) const;
  // Fills `f` (whose vectors already have the joint count: no allocation) from the state now.
  void FillFeedbackLocked(MonoTime now, bool sent, int64_t stream_sequence, CycleFeedback* f) const
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void Dispatch(const std::vector<PendingEvent>& events, const CycleFeedback* feedback,
                const std::vector<SetpointLatency>& latencies) ABSL_LOCKS_EXCLUDED(observers_mu_);

  const MachineConfig config_;
  drives::DriveGroup& drives_;
  Clock& clock_;
  const std::vector<model::JointLimits> limits_;
  const std::vector<int> module_ids_;  // copied at start: the drives are the cycle's alone
  const std::vector<std::string> module_labels_;  // per module index: "module 3 (joint 'a3')"
  std::vector<std::string> joint_names_;
  std::vector<int> joint_of_module_;  // module index -> joint index
  const double cycle_s_;
  const absl::Duration state_timeout_;
  const StepCheckOptions step_options_;

  std::atomic<bool> in_cycle_{false};
  // The cycle's own buffers, sized at construction and used only by the thread in RunCycle
  // (in_cycle_ keeps it to one), so that a cycle allocates nothing: the plan, the stream's part
  // of it, the setpoint in the module frame, the drives' answers, the outcome and the feedback
  // (the last one, which RunCycle returns and a shut-down box keeps returning).
  CyclePlan plan_;
  StreamCycle stream_cycle_;
  std::vector<double> module_setpoint_;
  std::vector<drives::ModuleState> module_states_;
  DriveIo io_;
  CycleOutcome outcome_;
  CycleFeedback feedback_;
  mutable Mutex thread_mu_;  // serialises Start and Shutdown
  std::unique_ptr<CycleThread> thread_ ABSL_GUARDED_BY(thread_mu_);

  // The commands' inputs and the state the cycle shares with them. Names ending in Locked need
  // it held.
  mutable Mutex mu_;
  // The lease has a lock of its own, after mu_ where both are taken, which the cycle never takes:
  // PrecheckMotion, which a flood of refused requests calls hundreds of times a second, takes only
  // it, so that the cycle thread never waits on mu_ for a caller the scheduler preempted while
  // holding it (absl::Mutex has no priority inheritance: a SCHED_FIFO cycle would wait as long
  // as that caller's normal-priority thread waits for a CPU).
  mutable Mutex lease_mu_ ABSL_ACQUIRED_AFTER(mu_);
  ControlLease lease_ ABSL_GUARDED_BY(lease_mu_);
  // state_ and shutdown_requested_ as PrecheckMotion reads them without mu_ (written with them).
  std::atomic<MachineState> state_seen_{MachineState::kIdle};
  std::atomic<bool> shutdown_seen_{false};
  MachineState state_ ABSL_GUARDED_BY(mu_) = MachineState::kIdle;
  std::string fault_reason_ ABSL_GUARDED_BY(mu_);
  bool shutdown_requested_ ABSL_GUARDED_BY(mu_) = false;
  bool reset_requested_ ABSL_GUARDED_BY(mu_) = false;
  bool halt_pending_ ABSL_GUARDED_BY(mu_) = false;  // the next drive access sends HALT
  bool pause_requested_ ABSL_GUARDED_BY(mu_) = false;
  double speed_override_percent_ ABSL_GUARDED_BY(mu_) = 100;
  MonoTime stop_started_ ABSL_GUARDED_BY(mu_){};
  std::optional<TrajectoryPlayer> player_ ABSL_GUARDED_BY(mu_);
  SetpointStream stream_ ABSL_GUARDED_BY(mu_);
  DriveSupervisor supervisor_ ABSL_GUARDED_BY(mu_);
  // The commanded motion (joint frame): the last setpoint sent and its velocity (zero after a
  // cycle without a setpoint). Before the first motion, and in FAULT, the measured position.
  CommandHistory history_ ABSL_GUARDED_BY(mu_);
  Eigen::VectorXd previous_setpoint_ ABSL_GUARDED_BY(mu_);  // before this cycle's, for FE
  Eigen::VectorXd measured_ ABSL_GUARDED_BY(mu_);
  Eigen::VectorXd following_error_ ABSL_GUARDED_BY(mu_);
  std::vector<bool> answered_ ABSL_GUARDED_BY(mu_);
  int64_t cycle_ ABSL_GUARDED_BY(mu_) = 0;
  MachineStats stats_ ABSL_GUARDED_BY(mu_);
  std::vector<PendingEvent> events_ ABSL_GUARDED_BY(mu_);

  Mutex observers_mu_;  // held while calling the observers
  std::vector<MachineObserver*> observers_ ABSL_GUARDED_BY(observers_mu_);
};

}  // namespace vrc::machine
