#include "internal/canbus/socketcan_bus.h"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/time/clock.h"

namespace vrc::canbus {

namespace {

std::string ErrnoText(int err) {
  char buf[256];
  // GNU strerror_r: returns a pointer to the text (in buf or a static string).
  const char* text = strerror_r(err, buf, sizeof(buf));
  return absl::StrFormat("%s (errno %d)", text, err);
}

// Names of the classes set in an error frame's id (linux/can/error.h).
std::string ErrorClasses(canid_t can_id) {
  static constexpr struct {
    canid_t bit;
    const char* name;
  } kClasses[] = {
      {CAN_ERR_TX_TIMEOUT, "tx timeout"},
      {CAN_ERR_LOSTARB, "lost arbitration"},
      {CAN_ERR_CRTL, "controller problem"},
      {CAN_ERR_PROT, "protocol violation"},
      {CAN_ERR_TRX, "transceiver status"},
      {CAN_ERR_ACK, "no ack on transmission"},
      {CAN_ERR_BUSOFF, "bus off"},
      {CAN_ERR_BUSERROR, "bus error"},
      {CAN_ERR_RESTARTED, "controller restarted"},
  };
  std::vector<std::string> names;
  for (const auto& c : kClasses) {
    if (can_id & c.bit) names.push_back(c.name);
  }
  if (names.empty()) names.push_back("unspecified");
  return absl::StrFormat("class 0x%X (%s)", can_id & CAN_ERR_MASK, absl::StrJoin(names, ", "));
}

}  // namespace

namespace socketcan_internal {

void EncodeFrame(const CanFrame& frame, can_frame* raw) {
  std::memset(raw, 0, sizeof(*raw));
  raw->can_id = frame.extended ? (frame.id | CAN_EFF_FLAG) : frame.id;
  raw->can_dlc = frame.dlc;
  std::memcpy(raw->data, frame.data.data(), frame.dlc);
}

absl::StatusOr<std::optional<CanFrame>> DecodeFrame(const can_frame& raw,
                                                    absl::string_view ifname) {
  if (raw.can_id & CAN_ERR_FLAG) {
    return absl::UnavailableError(
        absl::StrCat("CAN error frame on '", ifname, "': ", ErrorClasses(raw.can_id)));
  }
  if (raw.can_id & CAN_RTR_FLAG) return std::nullopt;
  CanFrame frame;
  frame.extended = (raw.can_id & CAN_EFF_FLAG) != 0;
  frame.id = raw.can_id & (frame.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
  // A classic controller may report a DLC of 9..15, which still carries 8 bytes.
  frame.dlc = raw.can_dlc > 8 ? 8 : raw.can_dlc;
  std::memcpy(frame.data.data(), raw.data, frame.dlc);
  return frame;
}

}  // namespace socketcan_internal

bool SocketCanAvailable(std::string* why_not) {
  const int fd = socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    const int err = errno;
    if (why_not != nullptr) {
      *why_not = absl::StrCat("socket(PF_CAN, SOCK_RAW, CAN_RAW) failed: ", ErrnoText(err),
                              "; this kernel offers no AF_CAN raw sockets (no can/can_raw module)");
    }
    return false;
  }
  close(fd);
  if (why_not != nullptr) why_not->clear();
  return true;
}

absl::StatusOr<std::unique_ptr<SocketCanBus>> SocketCanBus::Open(absl::string_view ifname) {
  if (ifname.empty() || ifname.size() >= IFNAMSIZ) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "CAN interface name '%s' must have 1 to %d characters", ifname, IFNAMSIZ - 1));
  }
  const std::string name(ifname);
  const int fd = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    const int err = errno;
    return absl::UnavailableError(absl::StrCat(
        "cannot open a raw CAN socket for '", name, "': ", ErrnoText(err),
        err == EAFNOSUPPORT ? "; this kernel has no AF_CAN (load the can and can_raw modules)"
                            : ""));
  }
  auto fail = [&](absl::Status status) {
    close(fd);
    return status;
  };
  const unsigned ifindex = if_nametoindex(name.c_str());
  if (ifindex == 0) {
    const int err = errno;
    return fail(absl::UnavailableError(
        absl::StrCat("CAN interface '", name, "' does not exist: ", ErrnoText(err))));
  }
  // Every error class, so a bus-off or a missing ack reaches the reader instead of a silence.
  const can_err_mask_t err_mask = CAN_ERR_MASK;
  if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof(err_mask)) != 0) {
    const int err = errno;
    return fail(absl::UnavailableError(
        absl::StrCat("cannot enable CAN error frames on '", name, "': ", ErrnoText(err))));
  }
  const int on = 1;
  if (setsockopt(fd, SOL_SOCKET, SO_TIMESTAMP, &on, sizeof(on)) != 0) {
    const int err = errno;
    return fail(absl::UnavailableError(absl::StrCat("cannot enable SO_TIMESTAMP on CAN socket of '",
                                                    name, "': ", ErrnoText(err))));
  }
  sockaddr_can addr;
  std::memset(&addr, 0, sizeof(addr));
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(ifindex);
  if (bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    const int err = errno;
    return fail(absl::UnavailableError(
        absl::StrCat("cannot bind a CAN socket to '", name, "': ", ErrnoText(err))));
  }
  const int wake_fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd < 0) {
    const int err = errno;
    return fail(absl::UnavailableError(
        absl::StrCat("cannot create the eventfd of CAN bus '", name, "': ", ErrnoText(err))));
  }
  return std::unique_ptr<SocketCanBus>(new SocketCanBus(name, fd, wake_fd));
}

SocketCanBus::SocketCanBus(std::string ifname, int socket_fd, int wake_fd)
    : ifname_(std::move(ifname)), socket_fd_(socket_fd), wake_fd_(wake_fd) {}

SocketCanBus::~SocketCanBus() {
  close(socket_fd_);
  close(wake_fd_);
}

void SocketCanBus::Close() {
  if (closed_.exchange(true)) return;
  const uint64_t one = 1;
  // Cannot fail short of a counter overflow: the eventfd is only ever written once.
  [[maybe_unused]] const ssize_t n = write(wake_fd_, &one, sizeof(one));
}

absl::Status SocketCanBus::Send(const CanFrame& frame) {
  if (absl::Status s = ValidateFrame(frame); !s.ok()) return s;
  if (closed_.load()) {
    return absl::CancelledError(absl::StrCat("CAN bus '", ifname_, "' is closed"));
  }
  can_frame raw;
  socketcan_internal::EncodeFrame(frame, &raw);
  const ssize_t n = write(socket_fd_, &raw, sizeof(raw));
  if (n == static_cast<ssize_t>(sizeof(raw))) return absl::OkStatus();
  if (n >= 0) {
    return absl::UnavailableError(
        absl::StrFormat("short write of a CAN frame (id 0x%X) to '%s': %d of %d bytes", frame.id,
                        ifname_, n, sizeof(raw)));
  }
  const int err = errno;
  const std::string what = absl::StrFormat("cannot send CAN frame id 0x%X on '%s': %s", frame.id,
                                           ifname_, ErrnoText(err));
  if (err == ENOBUFS || err == EAGAIN) {
    return absl::ResourceExhaustedError(absl::StrCat(what, " (transmit queue full)"));
  }
  return absl::UnavailableError(what);
}

absl::StatusOr<TimedFrame> SocketCanBus::Receive(absl::Duration timeout) {
  // The wait is measured on the monotonic clock, so a wall-clock step cannot stretch it.
  const bool forever = timeout == absl::InfiniteDuration();
  const auto start = std::chrono::steady_clock::now();
  while (true) {
    if (closed_.load()) {
      return absl::CancelledError(absl::StrCat("CAN bus '", ifname_, "' is closed"));
    }
    can_frame raw;
    iovec iov{&raw, sizeof(raw)};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timeval))];
    msghdr msg;
    std::memset(&msg, 0, sizeof(msg));
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof(control);
    const ssize_t n = recvmsg(socket_fd_, &msg, MSG_DONTWAIT);
    if (n >= 0) {
      if (n != static_cast<ssize_t>(sizeof(raw))) {
        return absl::UnavailableError(absl::StrFormat(
            "CAN bus '%s' returned a %d-byte frame (expected a %d-byte classic frame)", ifname_, n,
            sizeof(raw)));
      }
      absl::Time timestamp = absl::Now();
      for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMP) {
          timeval tv;
          std::memcpy(&tv, CMSG_DATA(c), sizeof(tv));
          timestamp = absl::TimeFromTimeval(tv);
        }
      }
      absl::StatusOr<std::optional<CanFrame>> decoded =
          socketcan_internal::DecodeFrame(raw, ifname_);
      if (!decoded.ok()) return decoded.status();
      if (!decoded->has_value()) continue;  // a remote frame
      return TimedFrame{**decoded, timestamp};
    }
    const int err = errno;
    if (err == EINTR) continue;
    if (err != EAGAIN && err != EWOULDBLOCK) {
      return absl::UnavailableError(
          absl::StrCat("cannot receive from CAN bus '", ifname_, "': ", ErrnoText(err)));
    }
    const absl::Duration left =
        timeout - absl::FromChrono(std::chrono::steady_clock::now() - start);
    if (!forever && left <= absl::ZeroDuration()) {
      return absl::DeadlineExceededError(
          absl::StrCat("no CAN frame on '", ifname_, "' within ", absl::FormatDuration(timeout)));
    }
    pollfd fds[2] = {{socket_fd_, POLLIN, 0}, {wake_fd_, POLLIN, 0}};
    timespec ts;
    timespec* tsp = nullptr;
    if (!forever) {
      ts = absl::ToTimespec(left);
      tsp = &ts;
    }
    // Whatever woke us (a frame, an error, Close, a signal), the next turn finds out.
    if (ppoll(fds, 2, tsp, nullptr) < 0 && errno != EINTR) {
      const int poll_err = errno;
      return absl::UnavailableError(
          absl::StrCat("cannot wait for CAN bus '", ifname_, "': ", ErrnoText(poll_err)));
    }
  }
}

}  // namespace vrc::canbus
