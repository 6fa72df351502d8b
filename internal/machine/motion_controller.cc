#include "internal/machine/motion_controller.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "internal/common/check.h"

namespace vrc::machine {

const char* MachineStateName(MachineState state) {
  switch (state) {
    case MachineState::kIdle:
      return "IDLE";
    case MachineState::kTrajectory:
      return "TRAJECTORY";
    case MachineState::kStream:
      return "STREAM";
    case MachineState::kStopping:
      return "STOPPING";
    case MachineState::kFault:
      return "FAULT";
    case MachineState::kShutdown:
      return "SHUTDOWN";
  }
  return "UNKNOWN";
}

namespace {

absl::Status ShuttingDown() {
  return absl::FailedPreconditionError("machine box is shutting down");
}

absl::Status Busy(MachineState s) {
  return absl::FailedPreconditionError(absl::StrCat("machine box is busy: ", MachineStateName(s)));
}

bool Moving(MachineState s) {
  return s == MachineState::kTrajectory || s == MachineState::kStream ||
         s == MachineState::kStopping;
}

std::vector<double> ToStd(const Eigen::VectorXd& v) {
  return std::vector<double>(v.data(), v.data() + v.size());
}

// Copies into a vector that already has v's size (the cycle's feedback): no allocation.
void CopyTo(const Eigen::VectorXd& v, std::vector<double>* out) {
  out->assign(v.data(), v.data() + v.size());
}

std::vector<std::string> ModuleLabels(const MachineConfig& config,
                                      const std::vector<int>& module_ids) {
  std::vector<std::string> labels(config.joints.size());
  for (const JointConfig& joint : config.joints) {
    const auto m = static_cast<size_t>(joint.module_index);
    const int id = m < module_ids.size() ? module_ids[m] : joint.module_index;
    labels[m] = absl::StrCat("module ", id, " (joint '", joint.name, "')");
  }
  return labels;
}

}  // namespace

absl::StatusOr<std::unique_ptr<MotionController>> MotionController::Create(
    MachineConfig config, drives::DriveGroup& drives, Clock& clock) {
  if (absl::Status s = ValidateMachineConfig(config); !s.ok()) return s;
  if (absl::Status s = CheckConfigMatchesDrives(config, drives.num_modules(), drives.module_ids());
      !s.ok()) {
    return s;
  }
  absl::StatusOr<std::vector<drives::ModuleLimits>> module_limits =
      drives.Discover(config.discover_timeout);
  if (!module_limits.ok()) return module_limits.status();
  absl::StatusOr<std::vector<model::JointLimits>> limits = EffectiveLimits(config, *module_limits);
  if (!limits.ok()) return limits.status();

  const absl::Duration state_timeout = config.cycle_period * config.state_timeout_fraction;
  if (absl::Status s = drives.RequestState(); !s.ok()) return s;
  absl::StatusOr<std::vector<drives::ModuleState>> states = drives.CollectState(state_timeout);
  if (!states.ok()) return states.status();
  if (static_cast<int>(states->size()) != drives.num_modules()) {
    return absl::InternalError(absl::StrCat("CollectState returned ", states->size(),
                                            " states for ", drives.num_modules(), " modules"));
  }
  std::unique_ptr<MotionController> c(
      new MotionController(std::move(config), drives, clock, *std::move(limits)));
  std::vector<std::string> silent;
  for (int m = 0; m < drives.num_modules(); ++m) {
    if (!(*states)[static_cast<size_t>(m)].answered) silent.push_back(c->ModuleLabel(m));
  }
  if (!silent.empty()) {
    return absl::UnavailableError(
        absl::StrCat("no initial state from ", absl::StrJoin(silent, ", ")));
  }
  MutexLock lock(&c->mu_);
  c->ProcessStatesLocked(*states);
  c->history_.q = c->measured_;
  c->previous_setpoint_ = c->measured_;
  c->following_error_.setZero();
  c->events_.clear();  // a fault found here is the initial state, not a change to report
  if (c->state_ == MachineState::kFault) c->fault_reason_ += "; Reset first";
  c->FillFeedbackLocked(clock.Now(), false, -1, &c->feedback_);
  return c;
}

MotionController::MotionController(MachineConfig config, drives::DriveGroup& drives, Clock& clock,
                                   std::vector<model::JointLimits> limits)
    : config_(std::move(config)),
      drives_(drives),
      clock_(clock),
      limits_(std::move(limits)),
      module_ids_(drives.module_ids()),
      module_labels_(ModuleLabels(config_, module_ids_)),
      cycle_s_(absl::ToDoubleSeconds(config_.cycle_period)),
      state_timeout_(config_.cycle_period * config_.state_timeout_fraction),
      step_options_{cycle_s_, config_.safety_tolerance},
      lease_(config_.lease_timeout),
      stream_(config_, limits_),
      supervisor_(module_labels_, config_.silent_cycles, config_.bus_error_cycles) {
  const size_t n = config_.joints.size();
  joint_of_module_.assign(n, -1);
  for (size_t j = 0; j < n; ++j) {
    joint_names_.push_back(config_.joints[j].name);
    joint_of_module_[static_cast<size_t>(config_.joints[j].module_index)] = static_cast<int>(j);
  }
  const auto dof = static_cast<Eigen::Index>(n);
  history_.q = Eigen::VectorXd::Zero(dof);
  history_.v = Eigen::VectorXd::Zero(dof);
  previous_setpoint_ = Eigen::VectorXd::Zero(dof);
  measured_ = Eigen::VectorXd::Zero(dof);
  following_error_ = Eigen::VectorXd::Zero(dof);
  answered_.assign(n, false);
  // The cycle's buffers at their sizes, so that no cycle allocates (see RunCycle).
  plan_.setpoint = Eigen::VectorXd::Zero(dof);
  stream_cycle_.setpoint = Eigen::VectorXd::Zero(dof);
  module_setpoint_.assign(n, 0.0);
  module_states_.resize(n);
  feedback_.setpoint.assign(n, 0.0);
  feedback_.measured.assign(n, 0.0);
  feedback_.following_error.assign(n, 0.0);
  feedback_.answered.assign(n, false);
  // Room for the state changes and stream latencies of a busy cycle (more only reallocate).
  constexpr size_t kEventsPerCycle = 16;
  events_.reserve(kEventsPerCycle);
  outcome_.events.reserve(kEventsPerCycle);
  outcome_.latencies.reserve(4);
}

MotionController::~MotionController() { Shutdown(); }

const std::string& MotionController::ModuleLabel(int module_index) const {
  return module_labels_[static_cast<size_t>(module_index)];
}

void MotionController::ToModule(const Eigen::VectorXd& q, std::vector<double>* out) const {
  out->resize(config_.joints.size());
  for (size_t j = 0; j < config_.joints.size(); ++j) {
    const JointConfig& joint = config_.joints[j];
    (*out)[static_cast<size_t>(joint.module_index)] =
        ModuleFromJoint(joint, q[static_cast<Eigen::Index>(j)]);
  }
}

// --- State changes ----------------------------------------------------------------------------

void MotionController::SetStateLocked(MachineState to, const std::string& reason) {
  if (to == state_) return;
  events_.push_back(PendingEvent{state_, to, reason});
  state_ = to;
  state_seen_.store(to);
}

void MotionController::EnterFaultLocked(const std::string& reason) {
  // The first reason is the cause; what follows from the halt is not news.
  if (state_ == MachineState::kFault || state_ == MachineState::kShutdown) return;
  ++stats_.faults;
  player_.reset();
  stream_.End();
  pause_requested_ = false;
  reset_requested_ = false;
  halt_pending_ = true;
  fault_reason_ = reason;
  SetStateLocked(MachineState::kFault, reason);
}

void MotionController::BeginStopLocked() {
  if (state_ == MachineState::kTrajectory) {
    stop_started_ = clock_.Now();
    SetStateLocked(MachineState::kStopping, "stop");
  } else if (state_ == MachineState::kStream) {
    const bool started = stream_.started();
    stream_.End();
    if (started) {
      stop_started_ = clock_.Now();
      SetStateLocked(MachineState::kStopping, "stop");
    } else {
      SetStateLocked(MachineState::kIdle, "stream stopped before it started");
    }
  }
}

// --- Command checks ---------------------------------------------------------------------------

absl::Status MotionController::CheckLeaseLocked(const LeaseToken& token) {
  MutexLock lease_lock(&lease_mu_);
  return lease_.Check(token, clock_.Now());
}

absl::Status MotionController::CheckCommandsAcceptedLocked() const {
  if (shutdown_requested_ || state_ == MachineState::kShutdown) {
    return ShuttingDown();
  }
  return absl::OkStatus();
}

absl::Status MotionController::CheckIdleLocked() const {
  if (state_ == MachineState::kFault) {
    return absl::FailedPreconditionError(
        absl::StrCat("machine box is in FAULT (", fault_reason_, "); Reset first"));
  }
  if (state_ != MachineState::kIdle) return Busy(state_);
  return absl::OkStatus();
}

// --- Commands ---------------------------------------------------------------------------------

absl::StatusOr<LeaseToken> MotionController::AcquireControl(absl::string_view client) {
  MutexLock lock(&mu_);
  if (absl::Status s = CheckCommandsAcceptedLocked(); !s.ok()) return s;
  MutexLock lease_lock(&lease_mu_);
  return lease_.Acquire(client, clock_.Now());
}

absl::Status MotionController::ReleaseControl(const LeaseToken& token) {
  MutexLock lock(&mu_);
  MutexLock lease_lock(&lease_mu_);
  return lease_.Release(token, clock_.Now());
}

absl::Status MotionController::ExecuteTrajectory(const LeaseToken& token,
                                                 interpolation::Trajectory trajectory) {
  // The whole check runs before taking the lock: the limits are immutable, and a long
  // trajectory takes a while to check, which must not hold up the cycle.
  absl::Status valid = absl::OkStatus();
  if (trajectory.joint_names.empty()) {
    trajectory.joint_names = joint_names_;
  } else if (trajectory.joint_names != joint_names_) {
    valid = absl::InvalidArgumentError(absl::StrCat(
        "trajectory refused: its joints [", absl::StrJoin(trajectory.joint_names, ", "),
        "] are not the machine's [", absl::StrJoin(joint_names_, ", "), "]"));
  }
  if (valid.ok()) {
    valid = ValidateForPlayback(trajectory, limits_, cycle_s_);
    if (!valid.ok()) {
      valid = absl::InvalidArgumentError(absl::StrCat("trajectory refused: ", valid.message()));
    }
  }
  MutexLock lock(&mu_);
  if (absl::Status s = CheckLeaseLocked(token); !s.ok()) return s;
  if (absl::Status s = CheckCommandsAcceptedLocked(); !s.ok()) return s;
  absl::Status s = valid;
  if (s.ok()) s = CheckIdleLocked();
  if (s.ok()) {
    s = CheckStartPosition(trajectory.points.front().positions, measured_, joint_names_,
                           config_.start_tolerance, "trajectory");
  }
  if (!s.ok()) {
    ++stats_.trajectories_refused;
    return s;
  }
  player_.emplace(std::move(trajectory), limits_, cycle_s_, speed_override_percent_ / 100);
  pause_requested_ = false;
  ++stats_.trajectories_accepted;
  SetStateLocked(MachineState::kTrajectory, "trajectory");
  return absl::OkStatus();
}

absl::Status MotionController::PrecheckMotion(absl::string_view client) const {
  // Without mu_ (see lease_mu_), but in FAULT, whose reason is under it (the arm is halted then).
  const MachineState state = state_seen_.load();
  // An unknown caller may be the holder while the box is idle; when it is not, nobody's motion
  // would be accepted, so a held lease answers for it.
  if (!client.empty() || state != MachineState::kIdle) {
    MutexLock lease_lock(&lease_mu_);
    if (absl::Status s = lease_.CheckHolder(client, clock_.Now()); !s.ok()) return s;
  }
  if (shutdown_seen_.load() || state == MachineState::kShutdown) return ShuttingDown();
  if (state == MachineState::kFault) {
    MutexLock lock(&mu_);
    return CheckIdleLocked();
  }
  if (state != MachineState::kIdle) return Busy(state);
  return absl::OkStatus();
}

absl::Status MotionController::OpenStream(const LeaseToken& token) {
  MutexLock lock(&mu_);
  if (absl::Status s = CheckLeaseLocked(token); !s.ok()) return s;
  if (absl::Status s = CheckCommandsAcceptedLocked(); !s.ok()) return s;
  if (absl::Status s = CheckIdleLocked(); !s.ok()) return s;
  stream_.Open();
  ++stats_.streams_opened;
  SetStateLocked(MachineState::kStream, "stream opened");
  return absl::OkStatus();
}

absl::StatusOr<PushOutcome> MotionController::PushSetpoint(const LeaseToken& token,
                                                           int64_t sequence,
                                                           absl::Span<const double> positions,
                                                           MonoTime client_send_time) {
  const MonoTime now = clock_.Now();
  MutexLock lock(&mu_);
  if (absl::Status s = CheckLeaseLocked(token); !s.ok()) return s;
  if (absl::Status s = CheckCommandsAcceptedLocked(); !s.ok()) return s;
  if (!stream_.open()) {
    return absl::FailedPreconditionError(
        absl::StrCat("no setpoint stream is open (machine box is ", MachineStateName(state_),
                     state_ == MachineState::kFault ? absl::StrCat(": ", fault_reason_) : "", ")"));
  }
  absl::StatusOr<PushOutcome> outcome =
      stream_.Push(sequence, positions, client_send_time, now, history_, measured_);
  if (!outcome.ok()) return outcome;
  ++stats_.stream_setpoints_received;
  if (*outcome == PushOutcome::kLate) ++stats_.late_setpoints;
  return outcome;
}

absl::Status MotionController::CloseStream(const LeaseToken& token) {
  MutexLock lock(&mu_);
  if (absl::Status s = CheckLeaseLocked(token); !s.ok()) return s;
  if (!stream_.open()) return absl::FailedPreconditionError("no setpoint stream is open");
  stream_.Close();
  return absl::OkStatus();
}

absl::Status MotionController::CancelStream(const LeaseToken& token) {
  MutexLock lock(&mu_);
  if (absl::Status s = CheckLeaseLocked(token); !s.ok()) return s;
  if (!stream_.open()) return absl::FailedPreconditionError("no setpoint stream is open");
  if (stream_.closing()) return absl::OkStatus();  // finished by its client; let it play out
  if (!stream_.started()) {
    stream_.End();
    SetStateLocked(MachineState::kIdle, "stream cancelled before it started");
    return absl::OkStatus();
  }
  ++stats_.watchdog_trips;
  EnterFaultLocked(absl::StrCat("setpoint stream of '", token.client,
                                "' cancelled mid-stream (client disconnected)"));
  return absl::OkStatus();
}

absl::Status MotionController::Stop() {
  MutexLock lock(&mu_);
  BeginStopLocked();
  return absl::OkStatus();
}

absl::Status MotionController::Pause(const LeaseToken& token) {
  MutexLock lock(&mu_);
  if (absl::Status s = CheckLeaseLocked(token); !s.ok()) return s;
  if (absl::Status s = CheckCommandsAcceptedLocked(); !s.ok()) return s;
  if (state_ != MachineState::kTrajectory) {
    return absl::FailedPreconditionError(absl::StrCat(
        "no trajectory is playing (machine box is ", MachineStateName(state_),
        state_ == MachineState::kStream ? "; a stream is paced by its client" : "", ")"));
  }
  pause_requested_ = true;
  return absl::OkStatus();
}

absl::Status MotionController::Resume(const LeaseToken& token) {
  MutexLock lock(&mu_);
  if (absl::Status s = CheckLeaseLocked(token); !s.ok()) return s;
  if (absl::Status s = CheckCommandsAcceptedLocked(); !s.ok()) return s;
  if (state_ != MachineState::kTrajectory) {
    return absl::FailedPreconditionError(
        absl::StrCat("no trajectory is playing (machine box is ", MachineStateName(state_), ")"));
  }
  pause_requested_ = false;
  return absl::OkStatus();
}

absl::Status MotionController::SetSpeedOverride(const LeaseToken& token, double percent) {
  MutexLock lock(&mu_);
  if (absl::Status s = CheckLeaseLocked(token); !s.ok()) return s;
  if (absl::Status s = CheckCommandsAcceptedLocked(); !s.ok()) return s;
  if (!(percent >= 0 && percent <= 100)) {
    return absl::InvalidArgumentError(
        absl::StrCat("speed override ", percent, " % outside [0, 100]"));
  }
  speed_override_percent_ = percent;
  return absl::OkStatus();
}

absl::Status MotionController::Reset(const LeaseToken& token) {
  MutexLock lock(&mu_);
  if (absl::Status s = CheckLeaseLocked(token); !s.ok()) return s;
  if (absl::Status s = CheckCommandsAcceptedLocked(); !s.ok()) return s;
  if (state_ != MachineState::kFault) {
    return absl::FailedPreconditionError(
        absl::StrCat("nothing to reset: machine box is ", MachineStateName(state_)));
  }
  reset_requested_ = true;
  return absl::OkStatus();
}

// --- The cycle --------------------------------------------------------------------------------

void MotionController::PlanSetpointLocked(MonoTime now, CyclePlan* plan) {
  switch (state_) {
    case MachineState::kIdle:
    case MachineState::kFault:
    case MachineState::kShutdown:
      return;
    case MachineState::kTrajectory: {
      VRC_CHECK(player_.has_value()) << "TRAJECTORY without a player";
      plan->first = !player_->started();
      const double target = pause_requested_ ? 0.0 : speed_override_percent_ / 100;
      player_->Next(target, &plan->setpoint);
      plan->has_setpoint = true;
      plan->source = CyclePlan::Source::kTrajectory;
      plan->source_time_s = player_->time_s();
      return;
    }
    case MachineState::kStopping: {
      if (now - stop_started_ > absl::ToChronoNanoseconds(config_.max_stop_duration)) {
        EnterFaultLocked(absl::StrCat("controlled stop did not come to rest within ",
                                      absl::FormatDuration(config_.max_stop_duration)));
        return;
      }
      if (player_) {
        plan->first = !player_->started();
        player_->Next(0.0, &plan->setpoint);
        plan->has_setpoint = true;
        plan->source = CyclePlan::Source::kStopRamp;
        plan->source_time_s = player_->time_s();
        return;
      }
      // Braking a stream along its last direction.
      if (AtRest(history_)) {
        SetStateLocked(MachineState::kIdle, "stopped");
        return;
      }
      BrakeStepInto(history_, limits_, cycle_s_, &plan->setpoint);
      plan->has_setpoint = true;
      plan->source = CyclePlan::Source::kStreamBraking;
      return;
    }
    case MachineState::kStream:
      PlanStreamLocked(now, plan);
      return;
  }
}

void MotionController::PlanStreamLocked(MonoTime now, CyclePlan* plan) {
  StreamCycle& cycle = stream_cycle_;
  stream_.PlanCycle(history_, &cycle);
  if (cycle.stall) ++stats_.stream_stall_cycles;
  switch (cycle.transition) {
    case StreamCycle::Transition::kNone:
      break;
    case StreamCycle::Transition::kIdle:
      SetStateLocked(MachineState::kIdle, cycle.reason);
      break;
    case StreamCycle::Transition::kStopping:
      stop_started_ = now;
      SetStateLocked(MachineState::kStopping, cycle.reason);
      break;
    case StreamCycle::Transition::kFault:
      ++stats_.watchdog_trips;
      EnterFaultLocked(cycle.reason);
      break;
  }
  plan->has_setpoint = cycle.has_setpoint;
  if (cycle.has_setpoint) plan->setpoint = cycle.setpoint;  // same size: no allocation
  plan->first = cycle.first;
  plan->source = CyclePlan::Source::kStream;
  plan->stream_setpoint = cycle.played;
  plan->stream_slot = cycle.slot;
  plan->stream_generation = cycle.generation;
}

std::string MotionController::SetpointWhat(const CyclePlan& plan) const {
  switch (plan.source) {
    case CyclePlan::Source::kTrajectory:
      return absl::StrFormat("trajectory (t=%.4f s)", plan.source_time_s);
    case CyclePlan::Source::kStopRamp:
      return absl::StrFormat("stop ramp (t=%.4f s)", plan.source_time_s);
    case CyclePlan::Source::kStreamBraking:
      return "stream braking";
    case CyclePlan::Source::kStream:
      return stream_cycle_.what();
    case CyclePlan::Source::kNone:
      break;
  }
  return "setpoint";
}

void MotionController::SafetyCheckLocked(CyclePlan* plan) {
  if (!plan->has_setpoint) return;
  const absl::Status s = CheckStep(plan->setpoint, plan->first ? nullptr : &history_, limits_,
                                   joint_names_, step_options_);
  if (s.ok()) return;
  ++stats_.safety_violations;
  EnterFaultLocked(
      absl::StrCat("safety check refused the ", SetpointWhat(*plan), ": ", s.message()));
  plan->has_setpoint = false;
  plan->stream_setpoint.reset();
}

bool MotionController::ProcessStatesLocked(const std::vector<drives::ModuleState>& states) {
  if (states.size() != config_.joints.size()) {
    ++stats_.state_errors;
    return false;
  }
  for (size_t m = 0; m < states.size(); ++m) {
    const size_t j = static_cast<size_t>(joint_of_module_[m]);
    const drives::ModuleState& st = states[m];
    answered_[j] = st.answered;
    if (st.answered) {
      measured_[static_cast<Eigen::Index>(j)] = JointFromModule(config_.joints[j], st.position);
    }
  }
  stats_.silent_answers += supervisor_.CountAnswers(states);
  following_error_ = previous_setpoint_ - measured_;
  if (state_ == MachineState::kFault || state_ == MachineState::kShutdown) return true;
  if (std::optional<std::string> fault = supervisor_.ModuleFault(states)) {
    EnterFaultLocked(*fault);
    return true;
  }
  if (config_.max_following_error > 0) {
    for (Eigen::Index j = 0; j < following_error_.size(); ++j) {
      if (answered_[static_cast<size_t>(j)] &&
          std::abs(following_error_[j]) > config_.max_following_error) {
        EnterFaultLocked(absl::StrFormat(
            "joint '%s' following error %.9g exceeds %.9g (setpoint %.9g, measured %.9g)",
            joint_names_[static_cast<size_t>(j)], following_error_[j], config_.max_following_error,
            previous_setpoint_[j], measured_[j]));
        return true;
      }
    }
  }
  return true;
}

void MotionController::FillFeedbackLocked(MonoTime now, bool sent, int64_t stream_sequence,
                                          CycleFeedback* f) const {
  f->cycle = cycle_;
  f->time = now;
  f->state = state_;
  if (state_ == MachineState::kFault) {
    f->fault_reason = fault_reason_;
  } else {
    f->fault_reason.clear();
  }
  f->setpoint_sent = sent;
  CopyTo(history_.q, &f->setpoint);
  CopyTo(measured_, &f->measured);
  CopyTo(following_error_, &f->following_error);
  f->answered = answered_;
  f->speed_override_percent = speed_override_percent_;
  f->time_scale = player_ ? player_->scale() : 0;
  f->paused = player_ && pause_requested_ && player_->scale() == 0;
  f->trajectory_time_s = player_ ? player_->time_s() : 0;
  f->trajectory_end_s = player_ ? player_->end_time_s() : 0;
  f->stream_sequence = stream_sequence;
  f->stream_queue = stream_.queued();
}

void MotionController::Halt() {
  const absl::Status s = drives_.Halt();
  MutexLock lock(&mu_);
  ++stats_.halts;
  if (!s.ok()) ++stats_.halt_errors;
}

const CycleFeedback& MotionController::RunCycle() {
  VRC_CHECK(!in_cycle_.exchange(true)) << "MotionController::RunCycle called concurrently";
  const MonoTime now = clock_.Now();
  {
    MutexLock lock(&mu_);
    if (state_ == MachineState::kShutdown) {
      in_cycle_.store(false);
      return feedback_;
    }
    PlanCycleLocked(now);
  }
  RunDrives();
  {
    MutexLock lock(&mu_);
    ApplyOutcomeLocked(now);
  }
  if (outcome_.halt) Halt();
  Dispatch(outcome_.events, &feedback_, outcome_.latencies);
  // Cleared, keeping their capacity (outcome_.events and events_ swap every cycle).
  outcome_.events.clear();
  outcome_.latencies.clear();
  in_cycle_.store(false);
  return feedback_;
}

void MotionController::PlanCycleLocked(MonoTime now) {
  CyclePlan& plan = plan_;
  plan.reset = reset_requested_ && state_ == MachineState::kFault;
  plan.has_setpoint = false;
  plan.first = false;
  plan.source = CyclePlan::Source::kNone;
  plan.source_time_s = 0;
  plan.stream_setpoint.reset();
  plan.stream_slot.reset();
  plan.stream_generation = 0;
  reset_requested_ = false;
  previous_setpoint_ = history_.q;
  PlanSetpointLocked(now, &plan);
  SafetyCheckLocked(&plan);
  plan.halt = halt_pending_;
  halt_pending_ = false;
}

void MotionController::RunDrives() {
  const CyclePlan& plan = plan_;
  DriveIo& io = io_;
  // HALT before RESET: a fault found at start-up halts, and a Reset in the same cycle must come
  // after it to clear it.
  if (plan.halt) Halt();
  io.reset = plan.reset ? drives_.Reset(config_.reset_timeout) : absl::OkStatus();
  io.send = absl::OkStatus();
  if (plan.has_setpoint) {
    ToModule(plan.setpoint, &module_setpoint_);
    io.send = drives_.SendSetpoints(module_setpoint_, config_.cycle_period);
    io.sent_at = clock_.Now();
  }
  io.watchdog = drives_.RefreshWatchdog();
  if (absl::Status request = drives_.RequestState(); request.ok()) {
    io.states = drives_.CollectState(state_timeout_, &module_states_);
  } else {
    io.states = request;
  }
}

void MotionController::ApplyOutcomeLocked(MonoTime now) {
  const CyclePlan& plan = plan_;
  const DriveIo& io = io_;
  ++stats_.cycles;
  std::optional<std::string> bus_error;  // the cycle's last one
  const bool sent = ApplySendLocked(plan, io, &bus_error, &outcome_.latencies);
  if (plan.stream_slot && state_ == MachineState::kStream) {
    // history_ is now the state at the end of this slot (played or braked through), which
    // PushSetpoint checks the next slot's setpoint against.
    stream_.SlotDone(*plan.stream_slot, plan.stream_generation);
  }
  if (!io.watchdog.ok()) {
    ++stats_.watchdog_errors;
    bus_error = absl::StrCat("RefreshWatchdog: ", io.watchdog.message());
  }
  const bool states_ok = ApplyStatesLocked(io.states, module_states_, &bus_error);
  if (plan.reset) ApplyResetLocked(io.reset, states_ok ? &module_states_ : nullptr);
  if (std::optional<std::string> fault = supervisor_.EndCycle(bus_error)) EnterFaultLocked(*fault);
  FinishMotionLocked(sent);
  outcome_.halt = halt_pending_;
  halt_pending_ = false;
  FillFeedbackLocked(now, sent, sent && plan.stream_setpoint ? plan.stream_setpoint->sequence : -1,
                     &feedback_);
  ++cycle_;
  outcome_.events.swap(events_);
}

bool MotionController::ApplySendLocked(const CyclePlan& plan, const DriveIo& io,
                                       std::optional<std::string>* bus_error,
                                       std::vector<SetpointLatency>* latencies) {
  if (!plan.has_setpoint) {
    history_.v.setZero();  // nothing sent: the drives stand at the last setpoint
    return false;
  }
  if (!io.send.ok()) {
    // The drives missed a step of the motion: continuing would ask them to catch up.
    ++stats_.send_errors;
    *bus_error = absl::StrCat("SendSetpoints: ", io.send.message());
    EnterFaultLocked(absl::StrCat("SendSetpoints failed: ", io.send.message()));
    return false;
  }
  ++stats_.setpoints_sent;
  AdvanceInPlace(plan.setpoint, cycle_s_, plan.first, &history_);
  if (plan.stream_setpoint) {
    ++stats_.stream_setpoints_played;
    latencies->push_back(
        SetpointLatency{plan.stream_setpoint->sequence,
                        plan.stream_setpoint->received - plan.stream_setpoint->client_send_time,
                        io.sent_at - plan.stream_setpoint->received});
  }
  return true;
}

bool MotionController::ApplyStatesLocked(const absl::Status& collected,
                                         const std::vector<drives::ModuleState>& states,
                                         std::optional<std::string>* bus_error) {
  if (!collected.ok()) {
    ++stats_.state_errors;
    *bus_error = absl::StrCat("state: ", collected.message());
    return false;
  }
  if (!ProcessStatesLocked(states)) {
    *bus_error = absl::StrCat("CollectState returned ", states.size(), " states for ",
                              config_.joints.size(), " modules");
    return false;
  }
  return true;
}

void MotionController::ApplyResetLocked(const absl::Status& reset,
                                        const std::vector<drives::ModuleState>* states) {
  ++stats_.resets;
  if (!reset.ok()) ++stats_.reset_errors;
  if (std::optional<std::string> failed = supervisor_.JudgeReset(reset, states)) {
    fault_reason_ = *std::move(failed);
  } else if (state_ == MachineState::kFault) {
    fault_reason_.clear();
    supervisor_.Clear();
    SetStateLocked(MachineState::kIdle, "reset");
  }
}

void MotionController::FinishMotionLocked(bool sent) {
  // Completion of a trajectory or of a stop ramp, now that its setpoint went out.
  if (player_ && sent) {
    if (state_ == MachineState::kTrajectory && player_->at_end()) {
      ++stats_.trajectories_completed;
      player_.reset();
      SetStateLocked(MachineState::kIdle, "trajectory completed");
    } else if (state_ == MachineState::kStopping && (player_->at_rest() || player_->at_end())) {
      player_.reset();
      SetStateLocked(MachineState::kIdle, "stopped");
    }
  }
  if (state_ == MachineState::kFault) {
    // Halted: the arm stands where it stopped; the next motion starts from there.
    history_.q = measured_;
    history_.v.setZero();
  }
  if (shutdown_requested_ && Moving(state_) && state_ != MachineState::kStopping) {
    BeginStopLocked();
  }
  if (shutdown_requested_ && (state_ == MachineState::kIdle || state_ == MachineState::kFault)) {
    halt_pending_ = true;
    SetStateLocked(MachineState::kShutdown, "shutdown");
  }
}

void MotionController::RecordCycleTiming(const CycleTiming& timing) {
  {
    MutexLock lock(&mu_);
    stats_.missed_cycles += timing.missed;
    stats_.max_jitter = std::max(stats_.max_jitter, timing.jitter);
  }
  MutexLock lock(&observers_mu_);
  for (MachineObserver* o : observers_) o->OnCycleTiming(timing);
}

void MotionController::Dispatch(const std::vector<PendingEvent>& events,
                                const CycleFeedback* feedback,
                                const std::vector<SetpointLatency>& latencies) {
  MutexLock lock(&observers_mu_);
  for (MachineObserver* o : observers_) {
    for (const PendingEvent& e : events) o->OnStateChange(e.from, e.to, e.reason);
    for (const SetpointLatency& l : latencies) o->OnSetpointLatency(l);
    if (feedback != nullptr) o->OnCycle(*feedback);
  }
}

absl::Status MotionController::Start() {
  MutexLock thread_lock(&thread_mu_);
  if (thread_ != nullptr) return absl::FailedPreconditionError("the cycle thread already runs");
  {
    MutexLock lock(&mu_);
    if (shutdown_requested_ || state_ == MachineState::kShutdown) {
      return absl::FailedPreconditionError("machine box is shut down");
    }
  }
  thread_ = std::make_unique<CycleThread>(clock_, config_.cycle_period,
                                          [this](const CycleTiming& timing) {
                                            RecordCycleTiming(timing);
                                            return RunCycle().state != MachineState::kShutdown;
                                          });
  thread_->Start(config_.realtime_priority);
  return absl::OkStatus();
}

CycleThreadStats MotionController::cycle_thread_stats() const {
  MutexLock thread_lock(&thread_mu_);
  return thread_ == nullptr ? CycleThreadStats{} : thread_->stats();
}

void MotionController::Shutdown() {
  MutexLock thread_lock(&thread_mu_);
  {
    MutexLock lock(&mu_);
    shutdown_requested_ = true;
    shutdown_seen_.store(true);
    if (state_ == MachineState::kTrajectory || state_ == MachineState::kStream) BeginStopLocked();
  }
  // The cycle thread finishes the stop, halts, and ends when the state is kShutdown.
  if (thread_ != nullptr) thread_->Join();
}

MachineStatus MotionController::status() const {
  MutexLock lock(&mu_);
  MachineStatus s;
  s.state = state_;
  if (state_ == MachineState::kFault) s.fault_reason = fault_reason_;
  {
    MutexLock lease_lock(&lease_mu_);
    s.controlled_by = lease_.holder(clock_.Now());
  }
  s.cycle = cycle_;
  s.measured = ToStd(measured_);
  s.setpoint = ToStd(history_.q);
  s.speed_override_percent = speed_override_percent_;
  if (player_) {
    s.paused = pause_requested_ && player_->scale() == 0;
    s.time_scale = player_->scale();
  }
  s.stream_open = stream_.open();
  s.stream_queue = stream_.queued();
  return s;
}

MachineStats MotionController::stats() const {
  MutexLock lock(&mu_);
  return stats_;
}

void MotionController::AddObserver(MachineObserver* observer) {
  VRC_CHECK(observer != nullptr) << "null observer";
  MutexLock lock(&observers_mu_);
  observers_.push_back(observer);
}

void MotionController::RemoveObserver(MachineObserver* observer) {
  MutexLock lock(&observers_mu_);
  observers_.erase(std::remove(observers_.begin(), observers_.end(), observer), observers_.end());
}

}  // namespace vrc::machine
