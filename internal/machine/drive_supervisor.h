// The motion controller's supervision of its drives (motion_controller.h, step 5 of a cycle):
// which module answers show a fault, a halt or a module silent for too long, when bus errors in
// consecutive cycles are too many, and whether a Reset cleared the fault. Each verdict names the
// module by the label the controller gives it ("module 3 (joint 'a3')").
//
// Thread-safety: none; a pure state machine (no threads, no clock). The controller calls it with
// its lock held.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/types/span.h"
#include "internal/drives/drive_group.h"

namespace vrc::machine {

class DriveSupervisor {
 public:
  // `module_labels`: one per module index. A module silent for `silent_cycles` consecutive
  // cycles, or bus errors in `bus_error_cycles` consecutive cycles, fault the box (both >= 1).
  DriveSupervisor(std::vector<std::string> module_labels, int silent_cycles, int bus_error_cycles);

  // One cycle's state answers, one per module (VRC_CHECK on the count): a module that answered
  // is no longer silent, one that did not has been silent one cycle longer. Returns how many
  // were silent in this cycle.
  int CountAnswers(absl::Span<const drives::ModuleState> states);

  // The first module, in module order, that must halt the arm: one that answered with a fault
  // ("module 3 (joint 'a3') reports a fault: <reason, or (no reason)>") or halted ("... is
  // halted"), or one silent for silent_cycles ("... gave no state answer for 3 cycles"). Uses the
  // silence counts of CountAnswers. nullopt when every module is fine.
  std::optional<std::string> ModuleFault(absl::Span<const drives::ModuleState> states) const;

  // Ends a cycle's bus-error count: `error` is the description of the cycle's last bus error
  // ("RefreshWatchdog: ...") or nullopt for a cycle without one, which ends the streak. Returns
  // the fault reason once the streak reaches bus_error_cycles ("bus errors in 3 consecutive
  // cycles, the last: ...").
  std::optional<std::string> EndCycle(const std::optional<std::string>& error);

  // The verdict on a Reset: the reset's status and the module states read after it (null when
  // they could not be read). nullopt when every module answered with neither fault nor halt;
  // else the reason the box stays in FAULT: "reset failed: <status>", "reset: no module state
  // after it", "reset: module 3 (joint 'a3') gave no state answer" / "... still reports a
  // fault: <reason>" / "... is still halted" (the first such module).
  std::optional<std::string> JudgeReset(const absl::Status& reset,
                                        const std::vector<drives::ModuleState>* states) const;

  // After a successful reset: no module counts as silent, no bus-error streak.
  void Clear();

 private:
  const std::vector<std::string> module_labels_;
  const int silent_cycles_;
  const int bus_error_cycles_;
  std::vector<int> silent_;  // per module: consecutive silent cycles
  int bus_error_streak_ = 0;
};

}  // namespace vrc::machine
