// PowerCubeGroup: the DriveGroup of PowerCube modules on one CAN bus (powercube_protocol.h).
//
// What each call puts on the bus (N modules):
//  - Discover: per module GETPARAM min/max position, max velocity, max acceleration and the
//    config word (5N queries); then, for each module whose SYNC_MOTION config bit differs from
//    synchronised_motion(), a SETPARAM of the config word with the bit set or cleared (acked).
//    The box calls Discover first: until then the modules run in whatever sync mode they had.
//  - Reset / Home: RESET / HOME to each module (acked), then RequestState + CollectState every
//    `poll_interval` (on the injected clock) until done or the timeout.
//  - Halt: the HALT broadcast (0x100 [02 00]).
//  - SendSetpoints: an FSTEP [0x0B 0x06 pos time_ms] to each module; with synchronised motion
//    then the STARTMOVE broadcast (0x100 [0F 00]), so every module starts its step at once
//    (libm5api's sync-motion setting). Without it a module moves on receipt of its step.
//    Synchronised motion is the default and what the machine box uses: the joints start each
//    cycle together instead of skewed by their frames' places on the bus.
//  - RefreshWatchdog: the WATCHDOG broadcast (0x100 [07 00]).
//  - RequestState: GETPARAM actual position and GETPARAM state word to each module (2N).
//  - CollectState: reads answers (skipping acks and anything else) until every module's
//    position and state word have arrived in this call, or the timeout.
// A cycle of the box (SendSetpoints, RefreshWatchdog, RequestState, CollectState) is 3N+2
// frames out and 3N in (the N step acks included): for N = 6, 38 frames, 3.7 ms of a 1 Mbit/s
// bus (canbus::FrameTime, worst-case stuffing), so a 10 ms cycle fits with room to spare.
//
// Answers carry no sequence number (the protocol has none): an answer to an earlier request that
// arrives late is taken as the current one.
//
// On a real interface the 2N queries of RequestState go out back to back: give the interface a
// transmit queue longer than that (`ip link set can0 txqueuelen 64`; the default of 10 overflows
// for 6 modules and Send returns RESOURCE_EXHAUSTED).
//
// Waiting: deadlines are on the injected vrc::Clock; a single wait for a frame is the bus's
// Receive(timeout). On a FakeClock the polling loops advance the clock by SleepUntil (so the
// simulated modules move) and a silent module costs `answer_timeout` of real time per poll.
//
// Thread-safety: as DriveGroup, one thread at a time. The bus and the clock are borrowed and
// must outlive the group; nothing else may receive from the same bus endpoint.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/functional/function_ref.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "absl/types/span.h"
#include "internal/canbus/can_bus.h"
#include "internal/common/clock.h"
#include "internal/drives/drive_group.h"
#include "internal/drives/powercube_protocol.h"

namespace vrc::drives {

struct PowerCubeGroupOptions {
  std::vector<int> module_ids;      // bus ids 1..31, distinct; module i is module_ids[i]
  bool synchronised_motion = true;  // steps start with a STARTMOVE broadcast
  // Reset/Home: the period of their state polls, and how long one poll waits for answers.
  absl::Duration poll_interval = absl::Milliseconds(10);
  absl::Duration answer_timeout = absl::Milliseconds(10);
};

class PowerCubeGroup final : public DriveGroup {
 public:
  // INVALID_ARGUMENT naming the bad value: no module ids, an id outside 1..31, a duplicate id,
  // a poll interval or answer timeout <= 0.
  static absl::StatusOr<std::unique_ptr<PowerCubeGroup>> Create(canbus::CanBus& bus,
                                                                vrc::Clock& clock,
                                                                PowerCubeGroupOptions options);

  int num_modules() const override { return static_cast<int>(ids_.size()); }
  const std::vector<int>& module_ids() const override { return ids_; }

  // Also sets each module's SYNC_MOTION config bit to synchronised_motion() (see above).
  // UNAVAILABLE names the ids silent to the limit queries or to the config write, with the bus.
  absl::StatusOr<std::vector<ModuleLimits>> Discover(absl::Duration timeout) override;
  // UNAVAILABLE names the modules still in fault (with their reasons) and those that did not
  // answer within `timeout`.
  absl::Status Reset(absl::Duration timeout) override;
  // DEADLINE_EXCEEDED names the modules not homed within `timeout`; FAILED_PRECONDITION names
  // modules that report a fault or HALT (they ignore HOME until Reset), as soon as seen.
  absl::Status Home(absl::Duration timeout) override;
  absl::Status Halt() override;
  // `step` is sent as whole ms (rounded): INVALID_ARGUMENT when it is outside 1..65535 ms, as
  // for a wrong count or a non-finite position (or one beyond float range); nothing is sent then.
  absl::Status SendSetpoints(absl::Span<const double> positions, absl::Duration step) override;
  absl::Status RefreshWatchdog() override;
  absl::Status RequestState() override;
  // A module is `answered` when both its position and its state word arrived in this call; the
  // state of a module that did not answer is the latest known (all false/0 before any answer).
  using DriveGroup::CollectState;
  absl::Status CollectState(absl::Duration timeout, std::vector<ModuleState>* states) override;
  bool synchronised_motion() const override { return synchronised_motion_; }

  // Frames CollectState/Discover read that were not an expected answer (acks, other traffic).
  uint64_t frames_skipped() const { return frames_skipped_; }

 private:
  PowerCubeGroup(canbus::CanBus& bus, vrc::Clock& clock, PowerCubeGroupOptions options);

  int IndexOf(int module_id) const;  // -1 when not ours
  absl::Status SendAll(absl::Span<const canbus::CanFrame> frames);
  // Reads frames for `timeout` (after it, only what is already queued), handing each answer of
  // one of our modules to `take` (which returns false for one it does not want: counted as
  // skipped), until `complete()`. OK on completion or timeout; the bus's error otherwise.
  // FunctionRef, not std::function: a capturing lambda in a std::function may allocate, and
  // CollectState runs every cycle.
  absl::Status ReadAnswers(absl::Duration timeout,
                           absl::FunctionRef<bool(int index, const powercube::Answer&)> take,
                           absl::FunctionRef<bool()> complete);

  struct PollResult {
    std::vector<int> failed;    // indices for which `fail` held
    std::vector<int> not_done;  // answered, but `done` did not hold
    std::vector<int> silent;    // did not answer the last poll
    bool all_done() const { return failed.empty() && not_done.empty() && silent.empty(); }
  };
  // RequestState + CollectState every poll interval until every module is `done`, one `fail`s
  // (may be null), or `timeout` has passed on the clock.
  absl::StatusOr<PollResult> Poll(absl::Duration timeout,
                                  const std::function<bool(const ModuleState&)>& done,
                                  const std::function<bool(const ModuleState&)>& fail);
  // "2, 5" for the given indices; with reasons: "2 (watchdog timeout), 5 (position limit)".
  std::string Ids(const std::vector<int>& indices, bool with_reasons = false) const;

  canbus::CanBus& bus_;
  vrc::Clock& clock_;
  const std::vector<int> ids_;
  const bool synchronised_motion_;
  const absl::Duration poll_interval_;
  const absl::Duration answer_timeout_;
  std::vector<ModuleState> state_;  // latest known, per module
  // The cycle's buffers, sized at construction so that the cycle allocates nothing: the frames
  // of one SendSetpoints or RequestState (at most 2N), and CollectState's per-module progress.
  std::vector<canbus::CanFrame> frames_;
  std::vector<bool> got_position_;
  std::vector<bool> got_state_;
  uint64_t frames_skipped_ = 0;
};

// The frames one cycle of the machine box puts on the bus for `num_modules` modules
// (SendSetpoints, RefreshWatchdog, RequestState, CollectState; see the top of this file): 3N+2
// out and 3N in.
int PowerCubeCycleFrames(int num_modules);

// OK when a cycle's frames (PowerCubeCycleFrames, each counted as an 8-byte frame with worst-case
// stuffing, canbus::FrameTime) fit in `cycle` on a 1 Mbit/s bus. INVALID_ARGUMENT otherwise: "6
// modules need 38 frames per cycle, 5.13ms of a 1 Mbit/s bus; choose a longer cycle".
absl::Status CheckCycleFitsOnBus(int num_modules, absl::Duration cycle);

}  // namespace vrc::drives
