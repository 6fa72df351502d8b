#include "internal/machine/drive_supervisor.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"
#include "internal/common/check.h"

namespace vrc::machine {

DriveSupervisor::DriveSupervisor(std::vector<std::string> module_labels, int silent_cycles,
                                 int bus_error_cycles)
    : module_labels_(std::move(module_labels)),
      silent_cycles_(silent_cycles),
      bus_error_cycles_(bus_error_cycles),
      silent_(module_labels_.size(), 0) {}

int DriveSupervisor::CountAnswers(absl::Span<const drives::ModuleState> states) {
  VRC_CHECK(states.size() == silent_.size())
      << states.size() << " module states for " << silent_.size() << " modules";
  int silent_now = 0;
  for (size_t m = 0; m < states.size(); ++m) {
    if (states[m].answered) {
      silent_[m] = 0;
    } else {
      ++silent_[m];
      ++silent_now;
    }
  }
  return silent_now;
}

std::optional<std::string> DriveSupervisor::ModuleFault(
    absl::Span<const drives::ModuleState> states) const {
  for (size_t m = 0; m < states.size() && m < silent_.size(); ++m) {
    const drives::ModuleState& st = states[m];
    if (st.answered && st.fault) {
      return absl::StrCat(module_labels_[m], " reports a fault: ",
                          st.fault_reason.empty() ? "(no reason)" : st.fault_reason);
    }
    if (st.answered && st.halted) return absl::StrCat(module_labels_[m], " is halted");
    if (silent_[m] >= silent_cycles_) {
      return absl::StrCat(module_labels_[m], " gave no state answer for ", silent_[m], " cycles");
    }
  }
  return std::nullopt;
}

std::optional<std::string> DriveSupervisor::EndCycle(const std::optional<std::string>& error) {
  if (!error) {
    bus_error_streak_ = 0;
    return std::nullopt;
  }
  ++bus_error_streak_;
  if (bus_error_streak_ < bus_error_cycles_) return std::nullopt;
  return absl::StrCat("bus errors in ", bus_error_streak_,
                      " consecutive cycles, the last: ", *error);
}

std::optional<std::string> DriveSupervisor::JudgeReset(
    const absl::Status& reset, const std::vector<drives::ModuleState>* states) const {
  if (!reset.ok()) return absl::StrCat("reset failed: ", reset.message());
  if (states == nullptr) return "reset: no module state after it";
  for (size_t m = 0; m < states->size(); ++m) {
    const drives::ModuleState& st = (*states)[m];
    const std::string& label = module_labels_[m];
    if (!st.answered) return absl::StrCat("reset: ", label, " gave no state answer");
    if (st.fault)
      return absl::StrCat("reset: ", label, " still reports a fault: ", st.fault_reason);
    if (st.halted) return absl::StrCat("reset: ", label, " is still halted");
  }
  return std::nullopt;
}

void DriveSupervisor::Clear() {
  std::fill(silent_.begin(), silent_.end(), 0);
  bus_error_streak_ = 0;
}

}  // namespace vrc::machine
