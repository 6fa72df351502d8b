#include "internal/drives/simulated_powercube.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "internal/common/check.h"
#include "internal/drives/powercube_protocol.h"

namespace vrc::drives {
namespace {

namespace pc = powercube;
namespace sb = powercube::state_bits;

// The integration substep. 1 ms resolves the 10 ms cycle of the box and a step's velocity
// re-planning; it is far below a PowerCube's own control period's effect on what the box sees.
constexpr Nanos kSubstep = std::chrono::milliseconds(1);

double Seconds(Nanos d) { return std::chrono::duration<double>(d).count(); }
Nanos ToNanos(absl::Duration d) { return Nanos(absl::ToInt64Nanoseconds(d)); }

bool Finite(const ModuleLimits& l) {
  return std::isfinite(l.min_position) && std::isfinite(l.max_position) &&
         std::isfinite(l.max_velocity) && std::isfinite(l.max_acceleration);
}

absl::Status ValidateConfig(const SimulatedPowerCubeConfig& c) {
  if (absl::Status s = pc::ValidateModuleId(c.id); !s.ok()) return s;
  const ModuleLimits& l = c.limits;
  const std::string who = absl::StrCat("simulated PowerCube ", c.id, ": ");
  if (!Finite(l)) {
    return absl::InvalidArgumentError(
        absl::StrCat(who, "limits must be finite, got [", l.min_position, ", ", l.max_position,
                     "] velocity ", l.max_velocity, " acceleration ", l.max_acceleration));
  }
  if (!(l.min_position < l.max_position)) {
    return absl::InvalidArgumentError(absl::StrCat(who, "min position ", l.min_position,
                                                   " is not below max position ", l.max_position));
  }
  if (!(l.max_velocity > 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat(who, "max velocity must be > 0, got ", l.max_velocity));
  }
  if (!(l.max_acceleration > 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat(who, "max acceleration must be > 0, got ", l.max_acceleration));
  }
  if (!(c.initial_position >= l.min_position && c.initial_position <= l.max_position)) {
    return absl::InvalidArgumentError(absl::StrCat(who, "initial position ", c.initial_position,
                                                   " is outside [", l.min_position, ", ",
                                                   l.max_position, "]"));
  }
  if (!(c.home_velocity >= 0) || !std::isfinite(c.home_velocity)) {
    return absl::InvalidArgumentError(
        absl::StrCat(who, "home velocity must be finite and >= 0, got ", c.home_velocity));
  }
  if (c.watchdog_timeout <= absl::ZeroDuration()) {
    return absl::InvalidArgumentError(absl::StrCat(who, "watchdog timeout must be > 0, got ",
                                                   absl::FormatDuration(c.watchdog_timeout)));
  }
  return absl::OkStatus();
}

// The constant velocity v_c with which a module at velocity v0, changing its velocity at
// a_max (|v_c - v0| / a_max seconds) and then holding v_c, covers `distance` in `seconds`:
// distance = v_c * seconds - (v_c - v0) * |v_c - v0| / (2 * a_max). Solvable when the distance
// beyond coasting, r = distance - v0 * seconds, is within a_max * seconds^2 / 2; beyond that
// the velocity change a_max * seconds (the most the step's time allows, towards r).
double StepVelocity(double distance, double v0, double seconds, double a_max) {
  const double r = distance - v0 * seconds;
  const double reach = a_max * seconds;
  if (std::abs(r) > 0.5 * reach * seconds) return v0 + std::copysign(reach, r);
  const double u = reach - std::sqrt(std::max(0.0, reach * reach - 2 * a_max * std::abs(r)));
  return v0 + std::copysign(u, r);
}

// Builds an answer the codec cannot reject (the id was validated at Create).
canbus::CanFrame Must(absl::StatusOr<canbus::CanFrame> f) {
  VRC_CHECK(f.ok()) << f.status();
  return *std::move(f);
}

}  // namespace

absl::StatusOr<std::unique_ptr<SimulatedPowerCube>> SimulatedPowerCube::Create(
    canbus::VirtualBus& bus, vrc::Clock& clock, SimulatedPowerCubeConfig config) {
  if (absl::Status s = ValidateConfig(config); !s.ok()) return s;
  std::unique_ptr<SimulatedPowerCube> m(new SimulatedPowerCube(bus, clock, std::move(config)));
  // Registered only once fully built: the bus may call the listener at once from another thread.
  SimulatedPowerCube* raw = m.get();
  m->listener_id_ = bus.AddListener([raw](const canbus::TimedFrame& f) { raw->OnFrame(f); });
  return m;
}

SimulatedPowerCube::SimulatedPowerCube(canbus::VirtualBus& bus, vrc::Clock& clock,
                                       SimulatedPowerCubeConfig config)
    : bus_(bus),
      clock_(clock),
      id_(config.id),
      watchdog_timeout_(config.watchdog_timeout),
      home_velocity_(config.home_velocity > 0 ? config.home_velocity
                                              : 0.5 * config.limits.max_velocity) {
  MutexLock lock(&mu_);
  limits_ = config.limits;
  t_ = clock.Now();
  position_ = config.initial_position;
  setpoint_ = config.initial_position;
  homed_ = config.homed;
  if (config.sync_motion) config_ |= pc::config_bits::kSyncMotion;
}

SimulatedPowerCube::~SimulatedPowerCube() {
  // Not under mu_: RemoveListener waits for a delivery in progress, which may need mu_.
  bus_.RemoveListener(listener_id_);
}

void SimulatedPowerCube::OnFrame(const canbus::TimedFrame& frame) {
  std::optional<canbus::CanFrame> answer;
  {
    MutexLock lock(&mu_);
    if (!connected_) return;
    // The frame's timestamp is wall-clock time (for candump); the module lives on the clock.
    const MonoTime now = clock_.Now();
    Advance(now);
    answer = Handle(frame.frame, now);
  }
  // Injected without mu_ held, so a reader of this module never waits on the bus.
  if (answer.has_value()) {
    const absl::Status s = bus_.Inject(*answer);
    VRC_CHECK(s.ok()) << s;
  }
}

std::optional<canbus::CanFrame> SimulatedPowerCube::Handle(const canbus::CanFrame& frame,
                                                           MonoTime now) {
  absl::StatusOr<pc::Request> decoded = pc::DecodeRequest(frame);
  if (!decoded.ok()) return {};  // not a request (an answer of another module, another protocol)
  const pc::Request& r = *decoded;
  if (!r.broadcast && r.module_id != id_) return {};

  std::optional<canbus::CanFrame> out;
  auto ignored = [&]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) -> std::optional<canbus::CanFrame> {
    ++frames_ignored_;
    return std::nullopt;
  };

  if (r.broadcast) {
    switch (r.command) {
      case pc::Command::kWatchdog:
        // The first refresh arms the watchdog, later ones restart its period.
        watchdog_armed_ = true;
        last_watchdog_ = now;
        break;
      case pc::Command::kStartMove:
        if (buffered_ && fault_bits_ == 0 && !halted_)
          StartStep(buffered_->target, buffered_->time, now);
        buffered_.reset();
        break;
      case pc::Command::kHalt:
        StopHere();
        halted_ = true;
        break;
      case pc::Command::kReset:
        Reset(now);
        break;
      case pc::Command::kHome:
        StartHoming();
        break;
      default:
        return ignored();
    }
    ++frames_handled_;
    return out;
  }

  if (r.query) {
    if (r.command != pc::Command::kGetParam || r.dlc < 2) return ignored();
    const auto param = static_cast<pc::Param>(r.sub);
    switch (param) {
      case pc::Param::kActFPos:
        out.emplace(Must(pc::EncodeParamAnswerFloat(id_, param, static_cast<float>(position_))));
        break;
      case pc::Param::kActFVel:
        out.emplace(Must(pc::EncodeParamAnswerFloat(id_, param, static_cast<float>(velocity_))));
        break;
      case pc::Param::kActState:
        out.emplace(Must(pc::EncodeParamAnswerU32(id_, param, StateWord())));
        break;
      case pc::Param::kActConfig:
        out.emplace(Must(pc::EncodeParamAnswerU32(id_, param, config_)));
        break;
      case pc::Param::kActFMinPos:
        out.emplace(
            Must(pc::EncodeParamAnswerFloat(id_, param, static_cast<float>(limits_.min_position))));
        break;
      case pc::Param::kActFMaxPos:
        out.emplace(
            Must(pc::EncodeParamAnswerFloat(id_, param, static_cast<float>(limits_.max_position))));
        break;
      case pc::Param::kActFMaxVel:
        out.emplace(
            Must(pc::EncodeParamAnswerFloat(id_, param, static_cast<float>(limits_.max_velocity))));
        break;
      case pc::Param::kActFMaxAcc:
        out.emplace(Must(
            pc::EncodeParamAnswerFloat(id_, param, static_cast<float>(limits_.max_acceleration))));
        break;
      case pc::Param::kDefVersion:
        out.emplace(Must(pc::EncodeParamAnswerU16(id_, param, 0x3518)));
        break;
      case pc::Param::kActFPosStateDio:
        out.emplace(Must(pc::EncodeExtendedAnswer(id_, pc::Command::kGetParam, r.sub,
                                                  static_cast<float>(position_),
                                                  pc::LongStateToShort(StateWord()), 0)));
        break;
      default:
        return ignored();
    }
    ++frames_handled_;
    return out;
  }

  // SET channel.
  switch (r.command) {
    case pc::Command::kReset:
      Reset(now);
      out.emplace(Must(pc::EncodeCommandAck(id_, r.command)));
      break;
    case pc::Command::kHalt:
      StopHere();
      halted_ = true;
      out.emplace(Must(pc::EncodeCommandAck(id_, r.command)));
      break;
    case pc::Command::kHome:
      StartHoming();
      out.emplace(Must(pc::EncodeCommandAck(id_, r.command)));
      break;
    case pc::Command::kSetParam: {
      if (r.dlc < 6) return ignored();
      const auto param = static_cast<pc::Param>(r.sub);
      if (param == pc::Param::kActConfig) {
        config_ = r.U32At(2);
        if ((config_ & pc::config_bits::kSyncMotion) == 0) buffered_.reset();
      } else {
        const double v = r.F32At(2);
        if (!std::isfinite(v)) return ignored();
        ModuleLimits l = limits_;
        switch (param) {
          case pc::Param::kActFMinPos:
            l.min_position = v;
            break;
          case pc::Param::kActFMaxPos:
            l.max_position = v;
            break;
          case pc::Param::kActFMaxVel:
            l.max_velocity = v;
            break;
          case pc::Param::kActFMaxAcc:
            l.max_acceleration = v;
            break;
          default:
            return ignored();
        }
        if (!(l.min_position < l.max_position) || !(l.max_velocity > 0) ||
            !(l.max_acceleration > 0)) {
          return ignored();
        }
        limits_ = l;
      }
      out.emplace(Must(pc::EncodeAck2(id_, r.command, r.sub)));
      break;
    }
    case pc::Command::kSetMove: {
      const bool plain = r.sub == static_cast<uint8_t>(pc::MotionType::kFStep);
      const bool ext = r.sub == static_cast<uint8_t>(pc::MotionType::kFStepExt);
      if ((!plain && !ext) || r.dlc < 8) return ignored();
      const double target = r.F32At(2);
      const absl::Duration time = absl::Milliseconds(r.U16At(6));
      // A halted or faulted module does not process motion commands (but still answers).
      if (fault_bits_ == 0 && !halted_ && AcceptStep(target, time)) {
        if (config_ & pc::config_bits::kSyncMotion) {
          buffered_ = BufferedStep{target, time};
        } else {
          StartStep(target, time, now);
        }
      }
      if (plain) {
        out.emplace(Must(pc::EncodeAck2(id_, r.command, r.sub)));
      } else {
        out.emplace(
            Must(pc::EncodeExtendedAnswer(id_, r.command, r.sub, static_cast<float>(position_),
                                          pc::LongStateToShort(StateWord()), 0)));
      }
      break;
    }
    default:
      return ignored();
  }
  ++frames_handled_;
  return out;
}

bool SimulatedPowerCube::AcceptStep(double target, absl::Duration time) {
  if (!std::isfinite(target) || target < limits_.min_position || target > limits_.max_position) {
    EnterFault(sb::kBeyondSoft,
               absl::StrFormat("position limit: step target %g outside [%g, %g]", target,
                               limits_.min_position, limits_.max_position));
    return false;
  }
  // The average velocity the step asks for, from the last commanded position (not the measured
  // one: a module that lags behind its setpoints is not asked for more because of its lag).
  const double distance = std::abs(target - setpoint_);
  const double seconds = absl::ToDoubleSeconds(time);
  const double needed = seconds > 0 ? distance / seconds : (distance > 0 ? INFINITY : 0);
  // Positions cross the bus as float32: each end of the step may be off by half an ulp of its
  // magnitude (FLT_EPSILON / 2 relative), so a host stepping at exactly max_velocity asks for a
  // little more by the wire's arithmetic alone. Allow that much, over the step's time.
  const double wire_rounding =
      seconds > 0 ? (std::abs(target) + std::abs(setpoint_)) * FLT_EPSILON / seconds : 0;
  if (needed > limits_.max_velocity * (1 + 1e-6) + wire_rounding + 1e-9) {
    EnterFault(sb::kTowError,
               absl::StrFormat("velocity limit: step of %g in %s needs %g, max velocity %g",
                               target - setpoint_, absl::FormatDuration(time), needed,
                               limits_.max_velocity));
    return false;
  }
  return true;
}

void SimulatedPowerCube::StartStep(double target, absl::Duration time, MonoTime now) {
  mode_ = Mode::kStep;
  target_ = target;
  setpoint_ = target;
  step_end_ = now + ToNanos(time);
  velocity_limit_ = limits_.max_velocity;
  // libm5api's moveStep(pos, time): the module is at pos when time is over. Within its limits it
  // gets there at the constant velocity (pos - position) / time, taking the change from its
  // present velocity at the step's start, as the host's cycle discretizes the motion: a change
  // of up to max_acceleration * time is that acceleration over the step (what the host's finite
  // differences of its setpoints check). Beyond either limit it ramps (see Integrate) and arrives
  // late.
  step_at_once_ = false;
  const double seconds = absl::ToDoubleSeconds(time);
  if (seconds > 0) {
    const double v = (target - position_) / seconds;
    // Both positions crossed the bus as float32 (see AcceptStep); so did the last step's.
    const double rounding = 2 * (std::abs(target) + std::abs(position_)) * FLT_EPSILON / seconds;
    const bool velocity_ok = std::abs(v) <= limits_.max_velocity * (1 + 1e-6) + rounding + 1e-9;
    const bool change_ok = std::abs(v - velocity_) <=
                           limits_.max_acceleration * seconds * (1 + 1e-6) + rounding + 1e-9;
    if (velocity_ok && change_ok) {
      step_at_once_ = true;
      velocity_ = v;
    }
  }
}

void SimulatedPowerCube::StartHoming() {
  if (fault_bits_ != 0 || halted_) return;
  mode_ = Mode::kHoming;
  target_ = 0;
  setpoint_ = 0;
  velocity_limit_ = home_velocity_;
  homed_ = false;
  buffered_.reset();
}

void SimulatedPowerCube::Reset(MonoTime now) {
  fault_bits_ = 0;
  fault_reason_.clear();
  halted_ = false;
  // A fresh watchdog period, or a module reset after a watchdog trip would trip again at once.
  if (watchdog_armed_) last_watchdog_ = now;
}

void SimulatedPowerCube::StopHere() {
  velocity_ = 0;
  mode_ = Mode::kIdle;
  setpoint_ = position_;
  buffered_.reset();
}

void SimulatedPowerCube::EnterFault(uint32_t bits, std::string reason) {
  fault_bits_ = sb::kError | bits;
  fault_reason_ = std::move(reason);
  StopHere();
}

void SimulatedPowerCube::Advance(MonoTime now) {
  for (;;) {
    const bool watching = watchdog_armed_ && fault_bits_ == 0;
    const MonoTime watchdog_deadline = last_watchdog_ + ToNanos(watchdog_timeout_);
    if (watching && t_ >= watchdog_deadline) {
      EnterFault(sb::kCommError, "watchdog timeout");
      continue;
    }
    if (t_ >= now) return;
    MonoTime next = now;
    // Stop at the watchdog deadline while it lies ahead (the check above trips it once reached).
    if (watching && watchdog_deadline > t_) next = std::min(next, watchdog_deadline);
    if (mode_ != Mode::kIdle) {
      next = std::min(next, t_ + kSubstep);
      // A substep ends on the step's end, so the last one before it plans to arrive on time.
      const bool in_step = mode_ == Mode::kStep && t_ < step_end_;
      if (in_step) next = std::min(next, step_end_);
      Integrate(Seconds(next - t_));
      // A step taken at once lands on its target (no rounding of the substeps adds up).
      if (in_step && step_at_once_ && next == step_end_) position_ = target_;
    }
    t_ = next;
  }
}

void SimulatedPowerCube::Integrate(double h) {
  if (h <= 0) return;
  const double a_max = limits_.max_acceleration;
  const double remaining = target_ - position_;
  const bool settling = mode_ != Mode::kStep || t_ >= step_end_;
  if (!settling && step_at_once_) {
    position_ += velocity_ * h;  // the step's constant velocity
    return;
  }
  double v_want;
  if (!settling) {
    // A step beyond the limits: the constant velocity that, reached from the present one at
    // a_max, would still arrive on time, re-planned from where the module is every substep,
    // within the velocity limit. When even that cannot arrive, full acceleration towards the
    // target: the module lags and catches up after the step's time or with the next step.
    v_want = StepVelocity(remaining, velocity_, Seconds(step_end_ - t_), a_max);
  } else {
    // Past the step's time (or homing): the fastest approach that can still stop on the target.
    const double stop_speed = std::sqrt(2 * a_max * std::abs(remaining));
    v_want = std::copysign(std::min(std::abs(remaining) / h, stop_speed), remaining);
  }
  v_want = std::clamp(v_want, -velocity_limit_, velocity_limit_);
  const double dv = std::clamp(v_want - velocity_, -a_max * h, a_max * h);
  velocity_ += dv;
  position_ += velocity_ * h;  // semi-implicit Euler: a feasible plan lands exactly
  if (settling && std::abs(target_ - position_) < 1e-12 && std::abs(velocity_) <= a_max * h) {
    position_ = target_;
    velocity_ = 0;
    if (mode_ == Mode::kHoming) homed_ = true;
    mode_ = Mode::kIdle;
  }
}

uint32_t SimulatedPowerCube::StateWord() const {
  uint32_t s = fault_bits_;
  if (homed_) s |= sb::kHome;
  if (halted_ || fault_bits_ != 0) s |= sb::kHalt;
  // Moving is actually moving (or about to: a target not reached): at the end of a step that
  // reached its target at rest the module is not in motion, though a next step may follow.
  const bool moving =
      velocity_ != 0 || (mode_ != Mode::kIdle && std::abs(target_ - position_) > 1e-12);
  s |= moving ? sb::kMotion : sb::kRampEnd;
  if (buffered_) s |= sb::kInProgress;
  return s;
}

double SimulatedPowerCube::position() {
  MutexLock lock(&mu_);
  Advance(clock_.Now());
  return position_;
}

double SimulatedPowerCube::velocity() {
  MutexLock lock(&mu_);
  Advance(clock_.Now());
  return velocity_;
}

double SimulatedPowerCube::commanded_position() {
  MutexLock lock(&mu_);
  Advance(clock_.Now());
  return setpoint_;
}

bool SimulatedPowerCube::homed() {
  MutexLock lock(&mu_);
  Advance(clock_.Now());
  return homed_;
}

bool SimulatedPowerCube::halted() {
  MutexLock lock(&mu_);
  Advance(clock_.Now());
  return halted_ || fault_bits_ != 0;
}

bool SimulatedPowerCube::fault() {
  MutexLock lock(&mu_);
  Advance(clock_.Now());
  return fault_bits_ != 0;
}

std::string SimulatedPowerCube::fault_reason() {
  MutexLock lock(&mu_);
  Advance(clock_.Now());
  return fault_reason_;
}

uint32_t SimulatedPowerCube::state_word() {
  MutexLock lock(&mu_);
  Advance(clock_.Now());
  return StateWord();
}

bool SimulatedPowerCube::sync_motion() {
  MutexLock lock(&mu_);
  return (config_ & pc::config_bits::kSyncMotion) != 0;
}

bool SimulatedPowerCube::watchdog_armed() {
  MutexLock lock(&mu_);
  return watchdog_armed_;
}

ModuleLimits SimulatedPowerCube::limits() {
  MutexLock lock(&mu_);
  return limits_;
}

uint64_t SimulatedPowerCube::frames_handled() {
  MutexLock lock(&mu_);
  return frames_handled_;
}

uint64_t SimulatedPowerCube::frames_ignored() {
  MutexLock lock(&mu_);
  return frames_ignored_;
}

void SimulatedPowerCube::SetConnected(bool connected) {
  MutexLock lock(&mu_);
  Advance(clock_.Now());
  connected_ = connected;
}

absl::StatusOr<std::unique_ptr<SimulatedArm>> SimulatedArm::Create(
    canbus::VirtualBus& bus, vrc::Clock& clock, int num_modules, SimulatedPowerCubeConfig common) {
  if (num_modules < 1 || num_modules > powercube::kMaxModuleId) {
    return absl::InvalidArgumentError(absl::StrCat(
        "a simulated arm has 1..", powercube::kMaxModuleId, " modules, not ", num_modules));
  }
  std::vector<SimulatedPowerCubeConfig> configs(num_modules, common);
  for (int i = 0; i < num_modules; ++i) configs[i].id = i + 1;
  return Create(bus, clock, std::move(configs));
}

absl::StatusOr<std::unique_ptr<SimulatedArm>> SimulatedArm::Create(
    canbus::VirtualBus& bus, vrc::Clock& clock, std::vector<SimulatedPowerCubeConfig> configs) {
  if (configs.empty()) return absl::InvalidArgumentError("a simulated arm needs a module");
  std::set<int> ids;
  for (const SimulatedPowerCubeConfig& c : configs) {
    if (!ids.insert(c.id).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("simulated arm: module id ", c.id, " appears twice"));
    }
  }
  std::unique_ptr<SimulatedArm> arm(new SimulatedArm());
  for (SimulatedPowerCubeConfig& c : configs) {
    absl::StatusOr<std::unique_ptr<SimulatedPowerCube>> m =
        SimulatedPowerCube::Create(bus, clock, std::move(c));
    if (!m.ok()) return m.status();
    arm->modules_.push_back(*std::move(m));
  }
  return arm;
}

std::vector<int> SimulatedArm::module_ids() const {
  std::vector<int> ids;
  for (const auto& m : modules_) ids.push_back(m->id());
  return ids;
}

SimulatedPowerCube& SimulatedArm::module(int id) {
  for (const auto& m : modules_) {
    if (m->id() == id) return *m;
  }
  VRC_CHECK(false) << "simulated arm has no module " << id;
  return *modules_.front();  // unreachable
}

std::vector<double> SimulatedArm::positions() {
  std::vector<double> p;
  for (const auto& m : modules_) p.push_back(m->position());
  return p;
}

std::vector<SimulatedPowerCubeConfig> SimulatedArmModules(absl::Span<const SimulatedJoint> joints) {
  std::vector<SimulatedPowerCubeConfig> configs;
  for (const SimulatedJoint& joint : joints) {
    const ModuleLimits& l = joint.joint_limits;
    SimulatedPowerCubeConfig c;
    c.id = joint.module_id;
    const double a = joint.sign * l.min_position + joint.offset;
    const double b = joint.sign * l.max_position + joint.offset;
    // The drives' own velocity and acceleration limits have headroom over the robot's (which
    // the box enforces, EffectiveLimits taking the lower): a plan may use 100 % of the robot's
    // limits, and a module that fell behind by the cycle's jitter (a step that started late ends
    // late) needs some velocity beyond the plan's to catch up.
    c.limits = {std::min(a, b), std::max(a, b), l.max_velocity * kSimulatedDriveHeadroom,
                l.max_acceleration * kSimulatedDriveHeadroom};
    const double q0 = joint.initial_position ? *joint.initial_position
                      : (l.min_position <= 0 && 0 <= l.max_position)
                          ? 0.0
                          : 0.5 * (l.min_position + l.max_position);
    c.initial_position = joint.sign * q0 + joint.offset;
    c.homed = true;
    configs.push_back(c);
  }
  return configs;
}

}  // namespace vrc::drives
