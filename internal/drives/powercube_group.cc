#include "internal/drives/powercube_group.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "internal/common/status_macros.h"

namespace vrc::drives {
namespace {

namespace pc = powercube;

Nanos ToNanos(absl::Duration d) { return Nanos(absl::ToInt64Nanoseconds(d)); }
absl::Duration ToDuration(Nanos d) { return absl::Nanoseconds(d.count()); }

// The limit queries of Discover, in the order of their slots.
constexpr std::array<pc::Param, 5> kDiscoverParams = {
    pc::Param::kActFMinPos, pc::Param::kActFMaxPos, pc::Param::kActFMaxVel, pc::Param::kActFMaxAcc,
    pc::Param::kActConfig};

// Adds what was being done to a bus error, keeping its code.
absl::Status WithContext(const absl::Status& s, absl::string_view what) {
  return absl::Status(s.code(), absl::StrCat(what, ": ", s.message()));
}

}  // namespace

absl::StatusOr<std::unique_ptr<PowerCubeGroup>> PowerCubeGroup::Create(
    canbus::CanBus& bus, vrc::Clock& clock, PowerCubeGroupOptions options) {
  if (options.module_ids.empty()) {
    return absl::InvalidArgumentError("a PowerCube group needs at least one module id");
  }
  std::set<int> seen;
  for (int id : options.module_ids) {
    VRC_RETURN_IF_ERROR(pc::ValidateModuleId(id));
    if (!seen.insert(id).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("PowerCube module id ", id, " appears twice in the group"));
    }
  }
  if (options.poll_interval <= absl::ZeroDuration()) {
    return absl::InvalidArgumentError(absl::StrCat("poll interval must be > 0, got ",
                                                   absl::FormatDuration(options.poll_interval)));
  }
  if (options.answer_timeout <= absl::ZeroDuration()) {
    return absl::InvalidArgumentError(absl::StrCat("answer timeout must be > 0, got ",
                                                   absl::FormatDuration(options.answer_timeout)));
  }
  return std::unique_ptr<PowerCubeGroup>(new PowerCubeGroup(bus, clock, std::move(options)));
}

PowerCubeGroup::PowerCubeGroup(canbus::CanBus& bus, vrc::Clock& clock,
                               PowerCubeGroupOptions options)
    : bus_(bus),
      clock_(clock),
      ids_(std::move(options.module_ids)),
      synchronised_motion_(options.synchronised_motion),
      poll_interval_(options.poll_interval),
      answer_timeout_(options.answer_timeout),
      state_(ids_.size()),
      got_position_(ids_.size(), false),
      got_state_(ids_.size(), false) {
  for (size_t i = 0; i < ids_.size(); ++i) state_[i].id = ids_[i];
  frames_.reserve(2 * ids_.size() + 1);
}

int PowerCubeGroup::IndexOf(int module_id) const {
  for (size_t i = 0; i < ids_.size(); ++i) {
    if (ids_[i] == module_id) return static_cast<int>(i);
  }
  return -1;
}

std::string PowerCubeGroup::Ids(const std::vector<int>& indices, bool with_reasons) const {
  std::vector<std::string> parts;
  for (int i : indices) {
    if (with_reasons && !state_[i].fault_reason.empty()) {
      parts.push_back(absl::StrCat(ids_[i], " (", state_[i].fault_reason, ")"));
    } else if (with_reasons && state_[i].halted) {
      parts.push_back(absl::StrCat(ids_[i], " (halted)"));
    } else {
      parts.push_back(absl::StrCat(ids_[i]));
    }
  }
  return absl::StrJoin(parts, ", ");
}

absl::Status PowerCubeGroup::SendAll(absl::Span<const canbus::CanFrame> frames) {
  for (const canbus::CanFrame& f : frames) {
    if (absl::Status s = bus_.Send(f); !s.ok()) {
      return WithContext(
          s, absl::StrFormat("sending PowerCube frame 0x%03X on bus '%s'", f.id, bus_.name()));
    }
  }
  return absl::OkStatus();
}

absl::Status PowerCubeGroup::ReadAnswers(absl::Duration timeout,
                                         absl::FunctionRef<bool(int, const pc::Answer&)> take,
                                         absl::FunctionRef<bool()> complete) {
  const MonoTime deadline = clock_.Now() + ToNanos(std::max(timeout, absl::ZeroDuration()));
  while (!complete()) {
    const MonoTime now = clock_.Now();
    // Past the deadline only what is already queued is read (Receive(0)), so a late answer that
    // is there is still taken but the loop does not wait.
    const absl::Duration wait = now >= deadline ? absl::ZeroDuration() : ToDuration(deadline - now);
    absl::StatusOr<canbus::TimedFrame> f = bus_.Receive(wait);
    if (!f.ok()) {
      if (absl::IsDeadlineExceeded(f.status())) return absl::OkStatus();
      return WithContext(f.status(),
                         absl::StrCat("reading PowerCube answers on bus '", bus_.name(), "'"));
    }
    absl::StatusOr<pc::Answer> a = pc::DecodeAnswer(f->frame);
    const int index = a.ok() ? IndexOf(a->module_id) : -1;
    if (index < 0 || !take(index, *a)) ++frames_skipped_;
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<ModuleLimits>> PowerCubeGroup::Discover(absl::Duration timeout) {
  const size_t n = ids_.size();
  std::vector<canbus::CanFrame> queries;
  for (int id : ids_) {
    for (pc::Param p : kDiscoverParams) {
      VRC_ASSIGN_OR_RETURN(canbus::CanFrame f, pc::EncodeGetParam(id, p));
      queries.push_back(f);
    }
  }
  VRC_RETURN_IF_ERROR(SendAll(queries));

  std::vector<ModuleLimits> limits(n);
  std::vector<uint32_t> config(n, 0);
  std::vector<std::array<bool, kDiscoverParams.size()>> got(n);
  for (auto& g : got) g.fill(false);
  size_t missing = n * kDiscoverParams.size();
  VRC_RETURN_IF_ERROR(ReadAnswers(
      timeout,
      [&](int i, const pc::Answer& a) {
        for (size_t slot = 0; slot < kDiscoverParams.size(); ++slot) {
          const pc::Param p = kDiscoverParams[slot];
          if (a.command != pc::Command::kGetParam || a.sub != static_cast<uint8_t>(p)) continue;
          if (p == pc::Param::kActConfig) {
            absl::StatusOr<uint32_t> v = pc::ParamU32(a, p);
            if (!v.ok()) return false;
            config[i] = *v;
          } else {
            absl::StatusOr<float> v = pc::ParamFloat(a, p);
            if (!v.ok()) return false;
            double& field = p == pc::Param::kActFMinPos   ? limits[i].min_position
                            : p == pc::Param::kActFMaxPos ? limits[i].max_position
                            : p == pc::Param::kActFMaxVel ? limits[i].max_velocity
                                                          : limits[i].max_acceleration;
            field = *v;
          }
          if (!got[i][slot]) {
            got[i][slot] = true;
            --missing;
          }
          return true;
        }
        return false;
      },
      [&] { return missing == 0; }));

  std::vector<int> silent;
  for (size_t i = 0; i < n; ++i) {
    if (std::find(got[i].begin(), got[i].end(), false) != got[i].end()) {
      silent.push_back(static_cast<int>(i));
    }
  }
  if (!silent.empty()) {
    return absl::UnavailableError(
        absl::StrCat("PowerCube modules ", Ids(silent), " on bus '", bus_.name(),
                     "' did not answer the limit queries within ", absl::FormatDuration(timeout)));
  }

  // libm5api's sync-motion setting is the module's SYNC_MOTION config bit; only modules whose
  // bit differs are written, keeping the rest of their config word.
  std::vector<canbus::CanFrame> writes;
  std::vector<bool> awaiting(n, false);
  size_t awaited = 0;
  for (size_t i = 0; i < n; ++i) {
    const bool has = (config[i] & pc::config_bits::kSyncMotion) != 0;
    if (has == synchronised_motion_) continue;
    const uint32_t want = synchronised_motion_ ? (config[i] | pc::config_bits::kSyncMotion)
                                               : (config[i] & ~pc::config_bits::kSyncMotion);
    VRC_ASSIGN_OR_RETURN(canbus::CanFrame f,
                         pc::EncodeSetParamU32(ids_[i], pc::Param::kActConfig, want));
    writes.push_back(f);
    awaiting[i] = true;
    ++awaited;
  }
  if (awaited > 0) {
    VRC_RETURN_IF_ERROR(SendAll(writes));
    VRC_RETURN_IF_ERROR(ReadAnswers(
        timeout,
        [&](int i, const pc::Answer& a) {
          if (!pc::IsAckOf(a, pc::Command::kSetParam, static_cast<uint8_t>(pc::Param::kActConfig)))
            return false;
          if (awaiting[i]) {
            awaiting[i] = false;
            --awaited;
          }
          return true;
        },
        [&] { return awaited == 0; }));
    silent.clear();
    for (size_t i = 0; i < n; ++i) {
      if (awaiting[i]) silent.push_back(static_cast<int>(i));
    }
    if (!silent.empty()) {
      return absl::UnavailableError(
          absl::StrCat("PowerCube modules ", Ids(silent), " on bus '", bus_.name(),
                       "' did not acknowledge the sync-motion config write within ",
                       absl::FormatDuration(timeout)));
    }
  }
  return limits;
}

absl::StatusOr<PowerCubeGroup::PollResult> PowerCubeGroup::Poll(
    absl::Duration timeout, const std::function<bool(const ModuleState&)>& done,
    const std::function<bool(const ModuleState&)>& fail) {
  const MonoTime deadline = clock_.Now() + ToNanos(timeout);
  for (;;) {
    VRC_RETURN_IF_ERROR(RequestState());
    VRC_ASSIGN_OR_RETURN(std::vector<ModuleState> states, CollectState(answer_timeout_));
    PollResult r;
    for (size_t i = 0; i < states.size(); ++i) {
      const int index = static_cast<int>(i);
      if (!states[i].answered) {
        r.silent.push_back(index);
      } else if (fail && fail(states[i])) {
        r.failed.push_back(index);
      } else if (!done(states[i])) {
        r.not_done.push_back(index);
      }
    }
    if (r.all_done() || !r.failed.empty()) return r;
    const MonoTime now = clock_.Now();
    if (now >= deadline) return r;
    // Sleeping on the injected clock: on a FakeClock this is what moves the simulated modules.
    clock_.SleepUntil(std::min(now + ToNanos(poll_interval_), deadline));
  }
}

absl::Status PowerCubeGroup::Reset(absl::Duration timeout) {
  std::vector<canbus::CanFrame> frames;
  for (int id : ids_) {
    VRC_ASSIGN_OR_RETURN(canbus::CanFrame f, pc::EncodeReset(id));
    frames.push_back(f);
  }
  VRC_RETURN_IF_ERROR(SendAll(frames));
  VRC_ASSIGN_OR_RETURN(
      PollResult r,
      Poll(
          timeout, [](const ModuleState& s) { return !s.fault && !s.halted; }, nullptr));
  if (r.all_done()) return absl::OkStatus();
  std::string msg = absl::StrCat("PowerCube modules on bus '", bus_.name(), "' after RESET and ",
                                 absl::FormatDuration(timeout), ":");
  if (!r.not_done.empty()) absl::StrAppend(&msg, " still in fault: ", Ids(r.not_done, true), ";");
  if (!r.silent.empty()) absl::StrAppend(&msg, " not answering: ", Ids(r.silent), ";");
  msg.pop_back();
  return absl::UnavailableError(msg);
}

absl::Status PowerCubeGroup::Home(absl::Duration timeout) {
  std::vector<canbus::CanFrame> frames;
  for (int id : ids_) {
    VRC_ASSIGN_OR_RETURN(canbus::CanFrame f, pc::EncodeHome(id));
    frames.push_back(f);
  }
  VRC_RETURN_IF_ERROR(SendAll(frames));
  VRC_ASSIGN_OR_RETURN(PollResult r,
                       Poll(
                           timeout, [](const ModuleState& s) { return s.homed && !s.moving; },
                           [](const ModuleState& s) { return s.fault || s.halted; }));
  if (!r.failed.empty()) {
    return absl::FailedPreconditionError(
        absl::StrCat("PowerCube modules ", Ids(r.failed, true), " on bus '", bus_.name(),
                     "' report a fault or HALT and ignore HOME; Reset them first"));
  }
  if (r.all_done()) return absl::OkStatus();
  std::vector<int> not_homed = r.not_done;
  not_homed.insert(not_homed.end(), r.silent.begin(), r.silent.end());
  std::sort(not_homed.begin(), not_homed.end());
  std::string msg = absl::StrCat("PowerCube modules ", Ids(not_homed), " on bus '", bus_.name(),
                                 "' not homed within ", absl::FormatDuration(timeout));
  if (!r.silent.empty()) absl::StrAppend(&msg, " (not answering: ", Ids(r.silent), ")");
  return absl::DeadlineExceededError(msg);
}

absl::Status PowerCubeGroup::Halt() { return SendAll({pc::BroadcastHalt()}); }

absl::Status PowerCubeGroup::SendSetpoints(absl::Span<const double> positions,
                                           absl::Duration step) {
  if (positions.size() != ids_.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "got ", positions.size(), " setpoints for a group of ", ids_.size(), " PowerCube modules"));
  }
  VRC_ASSIGN_OR_RETURN(const uint16_t time_ms, pc::StepTimeMs(step));
  std::vector<canbus::CanFrame>& frames = frames_;  // reserved for 2N frames: no allocation
  frames.clear();
  for (size_t i = 0; i < ids_.size(); ++i) {
    // The wire carries a float32: a double beyond its range would become inf.
    const float p = static_cast<float>(positions[i]);
    if (!std::isfinite(positions[i]) || !std::isfinite(p)) {
      return absl::InvalidArgumentError(absl::StrCat("setpoint ", i, " (module ", ids_[i], ") is ",
                                                     positions[i], ", not a finite float32"));
    }
    VRC_ASSIGN_OR_RETURN(canbus::CanFrame f, pc::EncodeStep(ids_[i], p, time_ms));
    frames.push_back(f);
  }
  if (synchronised_motion_) frames.push_back(pc::BroadcastStartMove());
  return SendAll(frames);
}

absl::Status PowerCubeGroup::RefreshWatchdog() { return SendAll({pc::BroadcastWatchdog()}); }

absl::Status PowerCubeGroup::RequestState() {
  std::vector<canbus::CanFrame>& frames = frames_;  // reserved for 2N frames: no allocation
  frames.clear();
  for (int id : ids_) {
    VRC_ASSIGN_OR_RETURN(canbus::CanFrame pos, pc::EncodeGetParam(id, pc::Param::kActFPos));
    VRC_ASSIGN_OR_RETURN(canbus::CanFrame state, pc::EncodeGetParam(id, pc::Param::kActState));
    frames.push_back(pos);
    frames.push_back(state);
  }
  return SendAll(frames);
}

absl::Status PowerCubeGroup::CollectState(absl::Duration timeout,
                                          std::vector<ModuleState>* states) {
  const size_t n = ids_.size();
  std::vector<bool>& got_position = got_position_;
  std::vector<bool>& got_state = got_state_;
  got_position.assign(n, false);
  got_state.assign(n, false);
  size_t complete = 0;
  for (ModuleState& s : state_) s.answered = false;
  VRC_RETURN_IF_ERROR(ReadAnswers(
      timeout,
      [&](int i, const pc::Answer& a) {
        if (a.command != pc::Command::kGetParam) return false;
        ModuleState& s = state_[i];
        if (a.sub == static_cast<uint8_t>(pc::Param::kActFPos)) {
          absl::StatusOr<float> v = pc::ParamFloat(a, pc::Param::kActFPos);
          if (!v.ok()) return false;
          s.position = *v;
          got_position[i] = true;
        } else if (a.sub == static_cast<uint8_t>(pc::Param::kActState)) {
          absl::StatusOr<uint32_t> v = pc::ParamU32(a, pc::Param::kActState);
          if (!v.ok()) return false;
          const pc::ModuleStatus st = pc::DecodeState(*v);
          s.homed = st.homed;
          s.moving = st.moving;
          s.halted = st.halted;
          s.fault = st.error;
          s.fault_reason = st.fault_reason;
          got_state[i] = true;
        } else {
          return false;
        }
        if (!s.answered && got_position[i] && got_state[i]) {
          s.answered = true;
          ++complete;
        }
        return true;
      },
      [&] { return complete == n; }));
  *states = state_;  // element-wise copies into a vector of the same size: no allocation
  return absl::OkStatus();
}

int PowerCubeCycleFrames(int num_modules) { return 6 * num_modules + 2; }

absl::Status CheckCycleFitsOnBus(int num_modules, absl::Duration cycle) {
  canbus::CanFrame worst;
  worst.dlc = 8;
  const int frames = PowerCubeCycleFrames(num_modules);
  const absl::Duration needed = frames * canbus::FrameTime(worst, 1e6);
  if (needed <= cycle) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrFormat("%d modules need %d frames per cycle, %s of a 1 Mbit/s bus; choose a "
                      "longer cycle",
                      num_modules, frames, absl::FormatDuration(needed)));
}

}  // namespace vrc::drives
