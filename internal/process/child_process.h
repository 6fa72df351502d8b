// Child processes of the tests and benches: a program started with its arguments, waited for
// until it listens (the "NAME listening on HOST:PORT" and "NAME metrics on HOST:PORT" lines every
// vrc server prints, see rpc/server.h), signalled, waited for with a timeout, and killed and
// reaped when its handle goes; a shell command run to completion; a program found on PATH; a free
// loopback port.
//
// Thread-safety: a ChildProcess is not thread-safe (one owner); the free functions share no
// state. Start forks: call it from the thread that outlives the child (the parent-death signal
// follows the forking thread, see prctl(2) PR_SET_PDEATHSIG).
#pragma once

#include <signal.h>
#include <sys/types.h>

#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"

namespace vrc::process {

// What a command run to completion printed on stdout, and its exit code (-1 when it did not
// exit normally or could not be started).
struct ExecResult {
  int exit_code = -1;
  std::string out;
};
// Runs a shell command to completion (popen), capturing stdout; stderr goes to the caller's.
ExecResult Exec(const std::string& command);

// A free loopback TCP port: bound and released, so another process may take it before the child
// binds it (a caller that passes it on retries on an early exit). INTERNAL when no socket binds.
absl::StatusOr<int> FreeLoopbackPort();

// A blocking TCP socket connected to 127.0.0.1:port (close-on-exec), which then sends `prefix`
// (if any) and nothing more: what the tests use as an idle or half-speaking client. -1 when it
// cannot connect (errno says why).
int ConnectLoopback(int port, const std::string& prefix = "");

// The first executable `name` in the directories of $PATH (as a shell finds it). NOT_FOUND
// naming it when none is there.
absl::StatusOr<std::string> FindOnPath(const std::string& name);

struct StartOptions {
  enum class Await {
    // The "listening on " line, the "metrics on " line unless the arguments hold
    // --metrics-listen none (or --metrics-listen=none), and the "health on " line when they hold
    // a --health-listen other than none.
    kServiceLines,
    // Nothing: Start returns once the child is forked (the caller probes its readiness).
    kNothing,
  };
  Await await = Await::kServiceLines;
  double timeout_s = 60;  // for the awaited lines
  // Empty: the child's stdout is a pipe this process reads (the awaited lines, then drained and
  // dropped) and its stderr is this process's. Otherwise both go to this file, created or
  // truncated; then nothing can be awaited on stdout.
  std::string output_path;
  // Sent to the child when the thread that started it ends (the child must not outlive a crashed
  // or killed parent).
  int parent_death_signal = SIGKILL;
  // On destruction: SIGTERM, then SIGKILL after this many seconds if it still runs; 0: SIGKILL.
  double stop_grace_s = 0;
};

class ChildProcess {
 public:
  // Starts `binary` (a path, not searched on PATH) with `args` (argv[1..]; argv[0] is `binary`),
  // stdin /dev/null, and waits as `options` say. Errors: INTERNAL when `binary` is not executable
  // or the pipe or fork fails; INVALID_ARGUMENT naming output_path or the await when it cannot be
  // written or cannot be met (lines awaited with output_path set); UNAVAILABLE when the child
  // exits or stays silent before the awaited lines (its output so far quoted).
  static absl::StatusOr<std::unique_ptr<ChildProcess>> Start(const std::string& binary,
                                                             std::vector<std::string> args,
                                                             const StartOptions& options = {});
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  // The address of the "listening on" line, "127.0.0.1:PORT"; "" when not awaited.
  const std::string& address() const { return address_; }
  // The address of the "metrics on" line; "" with metrics off or not awaited.
  const std::string& metrics_address() const { return metrics_; }
  // The address of the "health on" line (--health-listen); "" without one or not awaited.
  const std::string& health_address() const { return health_; }
  pid_t pid() const { return pid_; }

  // Sends a signal (SIGTERM, SIGKILL, SIGSTOP ...); nothing once the child was reaped.
  void Signal(int signal) const;
  // Waits up to timeout_s (0: just looks) for the child to exit and reaps it: its exit code, or
  // -N when signal N ended it. DEADLINE_EXCEEDED naming the pid while it runs;
  // FAILED_PRECONDITION when it was already reaped.
  absl::StatusOr<int> Wait(double timeout_s);

 private:
  ChildProcess() = default;
  pid_t pid_ = -1;
  bool reaped_ = false;
  double stop_grace_s_ = 0;
  int stdout_fd_ = -1;
  std::atomic<bool> stop_drain_{false};
  std::thread drain_;
  std::string address_;
  std::string metrics_;
  std::string health_;
};

}  // namespace vrc::process
