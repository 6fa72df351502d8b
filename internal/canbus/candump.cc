#include "internal/canbus/candump.h"

#include <pthread.h>
#include <sched.h>

#include <cerrno>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "internal/common/check.h"
#include "internal/common/file.h"

namespace vrc::canbus {

namespace {

std::string ErrnoText(int err) {
  char buf[256];
  const char* text = strerror_r(err, buf, sizeof(buf));  // GNU variant: returns the text
  return absl::StrFormat("%s (errno %d)", text, err);
}

// The most specific code for a failed file operation.
absl::Status FileError(int err, absl::string_view what) {
  const std::string message = absl::StrCat(what, ": ", ErrnoText(err));
  switch (err) {
    case ENOENT:
    case ENOTDIR:
      return absl::NotFoundError(message);
    case EACCES:
    case EPERM:
    case EROFS:
      return absl::PermissionDeniedError(message);
    case ENOSPC:
    case EDQUOT:
      return absl::ResourceExhaustedError(message);
    default:
      return absl::UnavailableError(message);
  }
}

int HexDigit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

bool AllDigits(absl::string_view s) {
  if (s.empty()) return false;
  for (char c : s) {
    if (!absl::ascii_isdigit(static_cast<unsigned char>(c))) return false;
  }
  return true;
}

absl::Status LineError(absl::StatusCode code, absl::string_view line, absl::string_view problem) {
  return absl::Status(code, absl::StrCat("candump line '", line, "': ", problem));
}

absl::Status BadLine(absl::string_view line, absl::string_view problem) {
  return LineError(absl::StatusCode::kInvalidArgument, line, problem);
}

// "(SECONDS.UUUUUU)" -> the time.
absl::StatusOr<absl::Time> ParseTimestamp(absl::string_view token, absl::string_view line) {
  const auto bad = [&] {
    return BadLine(line, absl::StrCat("timestamp '", token,
                                      "' is not '(SECONDS.UUUUUU)' (6 digits of microseconds)"));
  };
  if (token.size() < 4 || token.front() != '(' || token.back() != ')') return bad();
  const absl::string_view inside = token.substr(1, token.size() - 2);
  const size_t dot = inside.find('.');
  if (dot == absl::string_view::npos) return bad();
  const absl::string_view sec_text = inside.substr(0, dot);
  const absl::string_view usec_text = inside.substr(dot + 1);
  // 12 digits of seconds keep seconds * 10^6 far inside int64 (and reach the year 33658).
  if (!AllDigits(sec_text) || sec_text.size() > 12 || !AllDigits(usec_text) ||
      usec_text.size() != 6) {
    return bad();
  }
  int64_t sec = 0, usec = 0;
  if (!absl::SimpleAtoi(sec_text, &sec) || !absl::SimpleAtoi(usec_text, &usec)) return bad();
  return absl::FromUnixMicros(sec * 1000000 + usec);
}

// "ID#DATA" -> the frame.
absl::StatusOr<CanFrame> ParseFrame(absl::string_view token, absl::string_view line) {
  const size_t hash = token.find('#');
  if (hash == absl::string_view::npos) {
    return BadLine(line, absl::StrCat("frame '", token, "' has no '#' between id and data"));
  }
  const absl::string_view id_text = token.substr(0, hash);
  absl::string_view data_text = token.substr(hash + 1);
  CanFrame frame;
  uint32_t id = 0;
  bool id_hex = true;
  for (char c : id_text) {
    const int d = HexDigit(c);
    if (d < 0) id_hex = false;
    id = (id << 4) | static_cast<uint32_t>(d < 0 ? 0 : d);
  }
  if (!id_hex || (id_text.size() != 3 && id_text.size() != 8)) {
    return BadLine(line, absl::StrCat("CAN id '", id_text,
                                      "' is not 3 hex digits (standard frame) or 8 (extended)"));
  }
  frame.id = id;
  frame.extended = id_text.size() == 8;
  if (frame.extended && (id & 0x20000000u) != 0) {  // CAN_ERR_FLAG
    return LineError(
        absl::StatusCode::kUnimplemented, line,
        absl::StrCat("'", token, "' is an error frame (id has CAN_ERR_FLAG 0x20000000)",
                     ", which is not supported"));
  }
  if (frame.id > (frame.extended ? kMaxExtendedId : kMaxStandardId)) {
    return BadLine(line, absl::StrFormat("CAN id '%s' is 0x%X, more than the %s 0x%X", id_text, id,
                                         frame.extended ? "29-bit maximum" : "11-bit maximum",
                                         frame.extended ? kMaxExtendedId : kMaxStandardId));
  }
  if (absl::StartsWith(data_text, "#")) {
    return LineError(absl::StatusCode::kUnimplemented, line,
                     absl::StrCat("'", token, "' is a CAN FD frame, which is not supported"));
  }
  if (absl::StartsWith(data_text, "R") || absl::StartsWith(data_text, "r")) {
    return LineError(absl::StatusCode::kUnimplemented, line,
                     absl::StrCat("'", token, "' is a remote (RTR) frame, which is not supported"));
  }
  size_t i = 0;
  while (i < data_text.size()) {
    if (data_text[i] == '.') {
      ++i;
      continue;
    }
    if (data_text[i] == '_' && frame.dlc == 8) {
      // Classic CAN's DLC 9..15 after 8 data bytes: still 8 bytes, which is all CanFrame holds.
      const absl::string_view dlc_text = data_text.substr(i + 1);
      const int dlc = dlc_text.size() == 1 ? HexDigit(dlc_text[0]) : -1;
      if (dlc < 9) {
        return BadLine(line, absl::StrCat("DLC suffix '", data_text.substr(i),
                                          "' is not '_' and one hex digit 9..F"));
      }
      break;
    }
    const int hi = HexDigit(data_text[i]);
    const int lo = i + 1 < data_text.size() ? HexDigit(data_text[i + 1]) : -1;
    if (hi < 0 || lo < 0) {
      const bool odd = hi >= 0 && (i + 1 == data_text.size() || data_text[i + 1] == '.');
      return BadLine(
          line, absl::StrCat("data '", data_text, "' ",
                             odd ? "has an odd number of hex digits" : "is not hex byte pairs"));
    }
    if (frame.dlc == 8) {
      return BadLine(line, absl::StrCat("data '", data_text,
                                        "' has more than 8 bytes (a classic CAN frame's maximum)"));
    }
    frame.data[frame.dlc++] = static_cast<uint8_t>(hi << 4 | lo);
    i += 2;
  }
  return frame;
}

}  // namespace

absl::StatusOr<std::string> FormatCandumpLine(const TimedFrame& frame, absl::string_view ifname) {
  if (absl::Status s = ValidateFrame(frame.frame); !s.ok()) return s;
  if (frame.timestamp < absl::UnixEpoch() || frame.timestamp == absl::InfiniteFuture()) {
    return absl::InvalidArgumentError(absl::StrCat("candump timestamp ",
                                                   absl::FormatTime(frame.timestamp),
                                                   " is not a time since the Unix epoch"));
  }
  if (ifname.empty() || ifname.find_first_of(" \t\r\n") != absl::string_view::npos) {
    return absl::InvalidArgumentError(
        absl::StrCat("candump interface name '", ifname, "' is empty or contains whitespace"));
  }
  const int64_t micros = absl::ToUnixMicros(frame.timestamp);
  std::string line =
      absl::StrFormat("(%010d.%06d) %s ", micros / 1000000, micros % 1000000, ifname);
  const CanFrame& f = frame.frame;
  if (f.extended) {
    absl::StrAppendFormat(&line, "%08X#", f.id);
  } else {
    absl::StrAppendFormat(&line, "%03X#", f.id);
  }
  for (int i = 0; i < f.dlc; ++i) absl::StrAppendFormat(&line, "%02X", f.data[i]);
  return line;
}

absl::StatusOr<LoggedFrame> ParseCandumpLine(absl::string_view line) {
  if (absl::EndsWith(line, "\n")) line.remove_suffix(1);
  if (absl::EndsWith(line, "\r")) line.remove_suffix(1);
  const std::vector<absl::string_view> parts =
      absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
  const char kExpected[] = " (expected '(SECONDS.UUUUUU) IFNAME ID#DATA')";
  if (parts.empty()) return BadLine(line, absl::StrCat("is empty", kExpected));
  if (!absl::StartsWith(parts[0], "(")) {
    return BadLine(line, absl::StrCat("has no timestamp", kExpected));
  }
  if (parts.size() == 1) {
    return BadLine(line, absl::StrCat("has no interface name and frame", kExpected));
  }
  if (parts.size() == 2) {
    return BadLine(
        line, absl::StrCat(parts[1].find('#') != absl::string_view::npos ? "has no interface name"
                                                                         : "has no frame",
                           kExpected));
  }
  if (parts.size() > 4 || (parts.size() == 4 && parts[3] != "T" && parts[3] != "R")) {
    return BadLine(line, absl::StrCat("unexpected text '", parts[3], "' after the frame"));
  }
  LoggedFrame out;
  absl::StatusOr<absl::Time> timestamp = ParseTimestamp(parts[0], line);
  if (!timestamp.ok()) return timestamp.status();
  absl::StatusOr<CanFrame> frame = ParseFrame(parts[2], line);
  if (!frame.ok()) return frame.status();
  out.timed.timestamp = *timestamp;
  out.timed.frame = *frame;
  out.ifname = std::string(parts[1]);
  return out;
}

absl::StatusOr<std::vector<LoggedFrame>> ReadCandumpFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadTextFile(path, "candump log");
  if (!text.ok()) return text.status();
  std::vector<LoggedFrame> frames;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(*text, '\n')) {
    ++line_number;
    if (!absl::StartsWith(line, "(")) continue;
    absl::StatusOr<LoggedFrame> frame = ParseCandumpLine(line);
    if (!frame.ok()) {
      return absl::Status(frame.status().code(),
                          absl::StrCat(path, ":", line_number, ": ", frame.status().message()));
    }
    frames.push_back(*std::move(frame));
  }
  return frames;
}

absl::StatusOr<std::unique_ptr<CandumpWriter>> CandumpWriter::Open(const std::string& path,
                                                                   CandumpWriterOptions options) {
  FILE* file = std::fopen(path.c_str(), "we");  // "e": O_CLOEXEC
  if (file == nullptr) {
    return FileError(errno, absl::StrCat("cannot create candump log '", path, "'"));
  }
  return std::unique_ptr<CandumpWriter>(new CandumpWriter(path, file, options));
}

CandumpWriter::CandumpWriter(std::string path, FILE* file, CandumpWriterOptions options)
    : path_(std::move(path)), options_(options), file_(file) {
  if (!options_.background_flush) return;
  flusher_ = std::thread([this] { FlushLoop(); });
  if (options_.realtime_priority > 0) {
    sched_param param{};
    param.sched_priority = options_.realtime_priority;
    // Refused without the right (EPERM): the thread then runs at normal priority, which only
    // delays when a line reaches the file.
    (void)pthread_setschedparam(flusher_.native_handle(), SCHED_FIFO, &param);
  }
}

CandumpWriter::~CandumpWriter() { (void)Close(); }

void CandumpWriter::RecordError(const absl::Status& status) {
  if (first_error_.ok()) first_error_ = status;
}

absl::Status CandumpWriter::Write(const TimedFrame& frame, absl::string_view ifname) {
  absl::StatusOr<std::string> line = FormatCandumpLine(frame, ifname);
  MutexLock lock(&mu_);
  if (closed_) {
    return absl::FailedPreconditionError(
        absl::StrCat("candump log '", path_, "' is closed; cannot write to it"));
  }
  if (!line.ok()) {
    RecordError(line.status());
    return line.status();
  }
  line->push_back('\n');
  if (options_.background_flush) {
    pending_ += *line;
  } else if (std::fwrite(line->data(), 1, line->size(), file_) != line->size()) {
    const absl::Status failed =
        FileError(errno, absl::StrCat("cannot write candump log '", path_, "'"));
    RecordError(failed);
    return failed;
  }
  ++lines_written_;
  return absl::OkStatus();
}

absl::Status CandumpWriter::WriteOut(const std::string& text) {
  if (!text.empty() && std::fwrite(text.data(), 1, text.size(), file_) != text.size()) {
    return FileError(errno, absl::StrCat("cannot write candump log '", path_, "'"));
  }
  if (std::fflush(file_) != 0) {
    return FileError(errno, absl::StrCat("cannot flush candump log '", path_, "'"));
  }
  return absl::OkStatus();
}

void CandumpWriter::FlushLoop() {
  MutexLock lock(&mu_);
  while (true) {
    while (!flush_requested_ && !stopping_) cv_.Wait(&mu_);
    if (stopping_) return;  // Close writes the rest
    flush_requested_ = false;
    std::string text;
    text.swap(pending_);
    // The file's I/O without mu_: Write and Flush never wait for it.
    mu_.Unlock();
    const absl::Status s = WriteOut(text);
    mu_.Lock();
    if (!s.ok()) RecordError(s);
  }
}

absl::Status CandumpWriter::Flush() {
  MutexLock lock(&mu_);
  if (closed_) return first_error_;
  if (options_.background_flush) {
    flush_requested_ = true;
    cv_.NotifyOne();
  } else if (std::fflush(file_) != 0) {
    RecordError(FileError(errno, absl::StrCat("cannot flush candump log '", path_, "'")));
  }
  return first_error_;
}

absl::Status CandumpWriter::Close() {
  {
    MutexLock lock(&mu_);
    if (closed_) return first_error_;
    closed_ = true;  // Writes fail from here on
    stopping_ = true;
    cv_.NotifyOne();
  }
  if (flusher_.joinable()) flusher_.join();
  MutexLock lock(&mu_);
  std::string text;
  text.swap(pending_);
  if (absl::Status s = WriteOut(text); !s.ok()) RecordError(s);
  if (std::fclose(file_) != 0) {
    RecordError(FileError(errno, absl::StrCat("cannot close candump log '", path_, "'")));
  }
  file_ = nullptr;
  return first_error_;
}

uint64_t CandumpWriter::lines_written() const {
  MutexLock lock(&mu_);
  return lines_written_;
}

LoggingBus::LoggingBus(std::unique_ptr<CanBus> inner, CandumpWriter* log, WallClock wall_clock)
    : owned_(std::move(inner)),
      inner_(owned_.get()),
      log_(log),
      wall_clock_(std::move(wall_clock)) {
  VRC_CHECK(inner_ != nullptr) << "LoggingBus needs a bus";
  VRC_CHECK(log_ != nullptr) << "LoggingBus needs a CandumpWriter";
  VRC_CHECK(wall_clock_ != nullptr) << "LoggingBus needs a wall clock";
}

LoggingBus::LoggingBus(CanBus* inner, CandumpWriter* log, WallClock wall_clock)
    : inner_(inner), log_(log), wall_clock_(std::move(wall_clock)) {
  VRC_CHECK(inner_ != nullptr) << "LoggingBus needs a bus";
  VRC_CHECK(log_ != nullptr) << "LoggingBus needs a CandumpWriter";
  VRC_CHECK(wall_clock_ != nullptr) << "LoggingBus needs a wall clock";
}

absl::Status LoggingBus::Send(const CanFrame& frame) {
  absl::Status sent = inner_->Send(frame);
  if (sent.ok()) {
    // The writer keeps a failure for its Flush; the frame is on the bus either way.
    log_->Write(TimedFrame{frame, wall_clock_()}, inner_->name()).IgnoreError();
  }
  return sent;
}

absl::StatusOr<TimedFrame> LoggingBus::Receive(absl::Duration timeout) {
  absl::StatusOr<TimedFrame> got = inner_->Receive(timeout);
  if (got.ok()) log_->Write(*got, inner_->name()).IgnoreError();
  return got;
}

}  // namespace vrc::canbus
