// Recording and replaying CAN traffic in the log format of can-utils (`candump -l` writes it,
// `canplayer` reads it), one frame a line:
//
//   (1436509053.249713) vcan0 123#DEADBEEF
//   (1436509053.250021) vcan0 18FF0001#
//
// - the timestamp: Unix seconds (candump zero-pads them to 10 digits), '.', exactly 6 digits of
//   microseconds (canplayer refuses any other number of decimals);
// - the interface name;
// - the id in uppercase hex, 3 digits for a standard (11-bit) frame and 8 for an extended (29-bit)
//   one: the digit count, not the value, tells the formats apart ("00000123#" is extended);
// - '#', then the data bytes as uppercase hex pairs, nothing for dlc 0.
//
// Only classic data frames are supported: parsing a remote frame ("123#R"), a CAN FD frame
// ("123##0...") or an error frame (an 8-digit id with CAN_ERR_FLAG 0x20000000) is UNIMPLEMENTED.
// The parser also accepts what canplayer accepts beyond what candump writes: lowercase hex, '.'
// between data bytes ("123#11.2233.44"), a DLC suffix after 8 bytes ("..._F", read as dlc 8),
// any run of spaces or tabs between the fields, and candump -x's trailing direction ("T"/"R").
#pragma once

#include <cstdint>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "internal/canbus/can_bus.h"
#include "internal/common/mutex.h"

namespace vrc::canbus {

// One line of a candump log, without the newline. INVALID_ARGUMENT for an invalid frame
// (ValidateFrame), a timestamp before the Unix epoch (naming it), or an empty ifname or one
// containing whitespace.
absl::StatusOr<std::string> FormatCandumpLine(const TimedFrame& frame, absl::string_view ifname);

struct LoggedFrame {
  TimedFrame timed;
  std::string ifname;
};

// Parses one line (a trailing "\n" or "\r\n" is allowed). INVALID_ARGUMENT, quoting the line and
// naming the bad part, for: a missing part (timestamp, interface, frame), a timestamp that is not
// "(SECONDS.UUUUUU)", an id of other than 3 or 8 hex digits or too large for its format, a missing
// '#', odd or non-hex data, more than 8 data bytes, unexpected trailing text. UNIMPLEMENTED for
// remote, CAN FD and error frames.
absl::StatusOr<LoggedFrame> ParseCandumpLine(absl::string_view line);

// Reads a whole log. As canplayer does, lines that do not start with '(' (empty lines, candump's
// "DROPCOUNT: ..." notes, comments) are skipped. Errors: NOT_FOUND when the file cannot be read;
// the error of ParseCandumpLine prefixed with "<path>:<line number>: ".
absl::StatusOr<std::vector<LoggedFrame>> ReadCandumpFile(const std::string& path);

// Writes a candump log file.
//
// Errors of Write are also kept: Flush (and Close) return the first error any Write or flush
// met, so a caller that logs from several places checks once, at its flush. Error codes:
// INVALID_ARGUMENT as FormatCandumpLine; RESOURCE_EXHAUSTED when the disk is full; UNAVAILABLE for
// other I/O errors (with the errno text); FAILED_PRECONDITION after Close.
//
// With CandumpWriterOptions::background_flush, Write only appends to a memory buffer and Flush
// only asks a writer thread of the writer's own to hand the buffer to the kernel (fwrite, fflush)
// and returns at once: a real-time thread that logs never waits for the file (a write() to a busy
// disk can block for 100 ms). Errors of that thread are returned by a later Flush and by Close;
// Close writes what is left. A reader of the file sees a line a moment after its Flush.
//
// Thread-safety: every method is safe from any thread (a mutex guards the file), so a bus's
// sending and receiving threads can both log to one writer; lines never interleave.
struct CandumpWriterOptions {
  bool background_flush = false;
  // Background mode: SCHED_FIFO priority (1..99) of the writer thread when the process may use
  // it (else, and with 0, normal scheduling). Below a real-time logger's own, so that the file
  // is written soon after each Flush even on busy cores, and never in the logger's way.
  int realtime_priority = 0;
};

class CandumpWriter {
 public:
  // Creates (or truncates) `path`. Errors: NOT_FOUND when its directory does not exist,
  // PERMISSION_DENIED, UNAVAILABLE otherwise; each naming the path and the errno text.
  static absl::StatusOr<std::unique_ptr<CandumpWriter>> Open(const std::string& path,
                                                             CandumpWriterOptions options = {});

  ~CandumpWriter();  // closes the file (errors then are lost: call Close to see them)
  CandumpWriter(const CandumpWriter&) = delete;
  CandumpWriter& operator=(const CandumpWriter&) = delete;

  // Appends one line (buffered: call Flush to have it on disk, e.g. once a cycle).
  absl::Status Write(const TimedFrame& frame, absl::string_view ifname) ABSL_LOCKS_EXCLUDED(mu_);
  // Hands what was written to the kernel (fflush). Returns the first error so far.
  absl::Status Flush() ABSL_LOCKS_EXCLUDED(mu_);
  // Flushes and closes the file; later Writes fail with FAILED_PRECONDITION. Returns the first
  // error so far. Idempotent.
  absl::Status Close() ABSL_LOCKS_EXCLUDED(mu_);

  const std::string& path() const { return path_; }
  uint64_t lines_written() const ABSL_LOCKS_EXCLUDED(mu_);

 private:
  CandumpWriter(std::string path, FILE* file, CandumpWriterOptions options);
  void RecordError(const absl::Status& status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Background mode: the writer thread's loop, and its fwrite + fflush of `text` (mu_ not held;
  // Close calls it with mu_ held once the thread ended).
  void FlushLoop() ABSL_LOCKS_EXCLUDED(mu_);
  absl::Status WriteOut(const std::string& text);

  const std::string path_;
  const CandumpWriterOptions options_;
  mutable Mutex mu_;  // guards the fields below but file_
  // Not ABSL_GUARDED_BY: under mu_, but in background mode only the writer thread uses file_ (and
  // without mu_) until Close joined it.
  FILE* file_;
  bool closed_ ABSL_GUARDED_BY(mu_) = false;
  absl::Status first_error_ ABSL_GUARDED_BY(mu_);
  uint64_t lines_written_ ABSL_GUARDED_BY(mu_) = 0;
  // Background mode: lines not yet handed to the writer thread.
  std::string pending_ ABSL_GUARDED_BY(mu_);
  bool flush_requested_ ABSL_GUARDED_BY(mu_) = false;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  CondVar cv_;
  std::thread flusher_;
};

// A CanBus that logs every frame through it to a CandumpWriter, under the inner bus's name():
// a frame sent, once the inner Send succeeded, stamped with `wall_clock()` at that moment; a frame
// received, with the timestamp the inner bus gave it. Failed sends and receive errors are not
// logged. Log write errors do not fail Send or Receive (the bus did its work): the writer keeps
// them for its Flush.
//
// On the virtual bus a listener's answer is stamped while Send runs, so it logs with a timestamp
// a little before the command it answers (its line comes after, though: lines are in the order
// of the calls).
//
// Thread-safety: as the inner bus (one sender and one receiver at a time); `wall_clock` is called
// from both and must be thread-safe (absl::Now is). `log` must outlive this bus.
class LoggingBus final : public CanBus {
 public:
  using WallClock = std::function<absl::Time()>;

  // Owns `inner`.
  LoggingBus(std::unique_ptr<CanBus> inner, CandumpWriter* log, WallClock wall_clock = absl::Now);
  // Borrows `inner`, which must outlive this bus.
  LoggingBus(CanBus* inner, CandumpWriter* log, WallClock wall_clock = absl::Now);

  const std::string& name() const override { return inner_->name(); }
  absl::Status Send(const CanFrame& frame) override;
  absl::StatusOr<TimedFrame> Receive(absl::Duration timeout) override;
  void Close() override { inner_->Close(); }

  CanBus* inner() const { return inner_; }

 private:
  std::unique_ptr<CanBus> owned_;
  CanBus* const inner_;
  CandumpWriter* const log_;
  const WallClock wall_clock_;
};

}  // namespace vrc::canbus
