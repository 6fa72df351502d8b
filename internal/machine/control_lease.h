// One controlling client at a time: the machine box's commands that move the arm (or clear its
// faults) carry the LeaseToken their client got from Acquire. A second client is refused with
// FAILED_PRECONDITION ("machine box is controlled by 'hmi-1'"), not RESOURCE_EXHAUSTED: the box
// is not short of a resource that retrying frees, it is in a state (controlled by someone else)
// that the caller must change first (the holder releases, or its lease expires).
//
// A lease is cooperative, not authentication: it keeps two well-behaved clients from commanding
// the arm at once; the RPC layer authenticates clients if it must.
//
// Time: `now` is passed in (the controller's injected Clock). With a non-zero timeout a lease not
// used for that long expires; every successful Check renews it.
//
// Thread-safety: none; the owner serialises calls (MotionController holds its mutex).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/time/time.h"
#include "internal/common/clock.h"

namespace vrc::machine {

struct LeaseToken {
  uint64_t id = 0;     // 0 is never a valid lease
  std::string client;  // who holds it, as given to Acquire
};

class ControlLease {
 public:
  // timeout: zero for leases that never expire; otherwise > 0.
  explicit ControlLease(absl::Duration timeout = absl::ZeroDuration()) : timeout_(timeout) {}

  // A new lease for `client` (non-empty, else INVALID_ARGUMENT) when none is held or the held one
  // has expired. FAILED_PRECONDITION "machine box is controlled by '<holder>'" otherwise, also
  // when the holder asks again under the same name (it still has its token).
  absl::StatusOr<LeaseToken> Acquire(absl::string_view client, MonoTime now);

  // OK when `token` is the current, unexpired lease (and renews it). FAILED_PRECONDITION
  // otherwise: "no client controls the machine box; acquire control first", or "machine box is
  // controlled by '<holder>'" (the token is someone else's, stale, or has expired and was taken
  // over), or "control lease of '<client>' expired after 30s".
  absl::Status Check(const LeaseToken& token, MonoTime now);

  // Ends the lease. Errors as Check (releasing someone else's lease is refused).
  absl::Status Release(const LeaseToken& token, MonoTime now);

  // OK when no unexpired lease is held or `client` holds it (an empty client never does);
  // FAILED_PRECONDITION "machine box is controlled by '<holder>'" otherwise. Does not renew.
  absl::Status CheckHolder(absl::string_view client, MonoTime now) const;

  // The client holding an unexpired lease, if any.
  std::optional<std::string> holder(MonoTime now) const;

 private:
  bool Expired(MonoTime now) const;

  absl::Duration timeout_;
  uint64_t next_id_ = 1;
  uint64_t id_ = 0;  // 0: free
  std::string client_;
  MonoTime last_used_{};
};

}  // namespace vrc::machine
