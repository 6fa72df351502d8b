#include "internal/machine/drive_supervisor.h"

#include <gtest/gtest.h>

#include <vector>

namespace vrc::machine {
namespace {

std::vector<drives::ModuleState> AllAnswer() {
  std::vector<drives::ModuleState> states(2);
  for (drives::ModuleState& s : states) s.answered = true;
  return states;
}

DriveSupervisor Supervisor() {
  return DriveSupervisor({"module 11 (joint 'a2')", "module 12 (joint 'a1')"},
                         /*silent_cycles=*/3, /*bus_error_cycles=*/2);
}

TEST(DriveSupervisorTest, AModuleSilentForSilentCyclesFaultsAndAnAnswerEndsTheSilence) {
  DriveSupervisor supervisor = Supervisor();
  std::vector<drives::ModuleState> states = AllAnswer();
  states[1].answered = false;
  EXPECT_EQ(supervisor.CountAnswers(states), 1);
  EXPECT_EQ(supervisor.CountAnswers(states), 1);
  EXPECT_EQ(supervisor.ModuleFault(states), std::nullopt);
  EXPECT_EQ(supervisor.CountAnswers(AllAnswer()), 0);  // silence over
  EXPECT_EQ(supervisor.CountAnswers(states), 1);
  EXPECT_EQ(supervisor.CountAnswers(states), 1);
  EXPECT_EQ(supervisor.ModuleFault(states), std::nullopt);
  EXPECT_EQ(supervisor.CountAnswers(states), 1);
  EXPECT_EQ(supervisor.ModuleFault(states),
            "module 12 (joint 'a1') gave no state answer for 3 cycles");
  supervisor.Clear();
  EXPECT_EQ(supervisor.ModuleFault(states), std::nullopt);
}

TEST(DriveSupervisorTest, TheFirstModuleInFaultOrHaltedIsNamed) {
  DriveSupervisor supervisor = Supervisor();
  std::vector<drives::ModuleState> states = AllAnswer();
  supervisor.CountAnswers(states);
  EXPECT_EQ(supervisor.ModuleFault(states), std::nullopt);
  states[1].halted = true;
  EXPECT_EQ(supervisor.ModuleFault(states), "module 12 (joint 'a1') is halted");
  states[0].fault = true;
  EXPECT_EQ(supervisor.ModuleFault(states), "module 11 (joint 'a2') reports a fault: (no reason)");
  states[0].fault_reason = "watchdog timeout";
  EXPECT_EQ(supervisor.ModuleFault(states),
            "module 11 (joint 'a2') reports a fault: watchdog timeout");
  // A module that did not answer reports nothing: its last flags are old news.
  states[0].answered = false;
  states[1].answered = false;
  EXPECT_EQ(supervisor.ModuleFault(states), std::nullopt);
}

TEST(DriveSupervisorTest, BusErrorsFaultOnlyInConsecutiveCycles) {
  DriveSupervisor supervisor = Supervisor();
  EXPECT_EQ(supervisor.EndCycle("state: bus down"), std::nullopt);
  EXPECT_EQ(supervisor.EndCycle(std::nullopt), std::nullopt);  // streak over
  EXPECT_EQ(supervisor.EndCycle("state: bus down"), std::nullopt);
  EXPECT_EQ(supervisor.EndCycle("RefreshWatchdog: no buffer"),
            "bus errors in 2 consecutive cycles, the last: RefreshWatchdog: no buffer");
  EXPECT_EQ(supervisor.EndCycle("RefreshWatchdog: no buffer"),
            "bus errors in 3 consecutive cycles, the last: RefreshWatchdog: no buffer");
  supervisor.Clear();
  EXPECT_EQ(supervisor.EndCycle("state: bus down"), std::nullopt);
}

TEST(DriveSupervisorTest, AResetClearsOnlyWhenEveryModuleAnswersFine) {
  const DriveSupervisor supervisor = Supervisor();
  std::vector<drives::ModuleState> states = AllAnswer();
  EXPECT_EQ(supervisor.JudgeReset(absl::OkStatus(), &states), std::nullopt);
  EXPECT_EQ(supervisor.JudgeReset(absl::UnavailableError("module 12 still in fault"), &states),
            "reset failed: module 12 still in fault");
  EXPECT_EQ(supervisor.JudgeReset(absl::OkStatus(), nullptr), "reset: no module state after it");
  states[1].halted = true;
  EXPECT_EQ(supervisor.JudgeReset(absl::OkStatus(), &states),
            "reset: module 12 (joint 'a1') is still halted");
  states[1].fault = true;
  states[1].fault_reason = "position limit";
  EXPECT_EQ(supervisor.JudgeReset(absl::OkStatus(), &states),
            "reset: module 12 (joint 'a1') still reports a fault: position limit");
  states[0].answered = false;
  EXPECT_EQ(supervisor.JudgeReset(absl::OkStatus(), &states),
            "reset: module 11 (joint 'a2') gave no state answer");
}

}  // namespace
}  // namespace vrc::machine
