#include "internal/machine/control_lease.h"

#include "absl/strings/str_cat.h"

namespace vrc::machine {
namespace {

absl::Status ControlledBy(absl::string_view holder) {
  return absl::FailedPreconditionError(absl::StrCat("machine box is controlled by '", holder, "'"));
}

}  // namespace

bool ControlLease::Expired(MonoTime now) const {
  if (id_ == 0 || timeout_ == absl::ZeroDuration()) return false;
  return now - last_used_ > absl::ToChronoNanoseconds(timeout_);
}

absl::Status ControlLease::CheckHolder(absl::string_view client, MonoTime now) const {
  if (id_ == 0 || Expired(now) || (!client.empty() && client == client_)) {
    return absl::OkStatus();
  }
  return ControlledBy(client_);
}

absl::StatusOr<LeaseToken> ControlLease::Acquire(absl::string_view client, MonoTime now) {
  if (client.empty()) return absl::InvalidArgumentError("client name is empty");
  if (id_ != 0 && !Expired(now)) return ControlledBy(client_);
  id_ = next_id_++;
  client_ = std::string(client);
  last_used_ = now;
  return LeaseToken{id_, client_};
}

absl::Status ControlLease::Check(const LeaseToken& token, MonoTime now) {
  if (id_ == 0) {
    return absl::FailedPreconditionError(
        "no client controls the machine box; acquire control first");
  }
  if (token.id != id_) {
    if (Expired(now)) {
      return absl::FailedPreconditionError(
          "no client controls the machine box; acquire control first");
    }
    return ControlledBy(client_);
  }
  if (Expired(now)) {
    // Its own lease ran out; nobody took over yet, but the holder must acquire again, since it
    // may have been out of touch for a while.
    const std::string who = client_;
    id_ = 0;
    client_.clear();
    return absl::FailedPreconditionError(absl::StrCat("control lease of '", who, "' expired after ",
                                                      absl::FormatDuration(timeout_)));
  }
  last_used_ = now;
  return absl::OkStatus();
}

absl::Status ControlLease::Release(const LeaseToken& token, MonoTime now) {
  if (absl::Status s = Check(token, now); !s.ok()) return s;
  id_ = 0;
  client_.clear();
  return absl::OkStatus();
}

std::optional<std::string> ControlLease::holder(MonoTime now) const {
  if (id_ == 0 || Expired(now)) return std::nullopt;
  return client_;
}

}  // namespace vrc::machine
