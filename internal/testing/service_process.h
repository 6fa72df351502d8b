// A vrc server started as a real child process for cross-service tests and benchmarks: runs the
// binary, waits for the "NAME listening on HOST:PORT" line it prints (see rpc/server.h), and
// kills it when destroyed. Its stderr goes to the parent's stderr (the test log).
//
// Thread-safety: not thread-safe.
#pragma once

#include <sys/types.h>

#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"

namespace vrc::testing {

// What a command run to completion printed on stdout, and its exit code (-1 when it did not
// exit normally or could not be started).
struct ExecResult {
  int exit_code = -1;
  std::string out;
};
// Runs a shell command to completion (popen), capturing stdout; stderr goes to the caller's.
ExecResult Exec(const std::string& command);

// A program of this build tree: BUILD_DIR/bin/NAME.
std::string Bin(const std::string& name);

// The whole content of a file; "" when it cannot be read.
std::string ReadFile(const std::string& path);

class ServiceProcess {
 public:
  // Starts `binary` with `args` and waits up to timeout_s for its "listening on" line (and its
  // "metrics on" line unless the args say --metrics-listen none). Errors: INTERNAL when the
  // binary cannot be started, UNAVAILABLE when it exits or stays silent (its last output quoted).
  static absl::StatusOr<std::unique_ptr<ServiceProcess>> Start(const std::string& binary,
                                                               std::vector<std::string> args,
                                                               double timeout_s = 60);
  ~ServiceProcess();

  const std::string& address() const { return address_; }          // "127.0.0.1:PORT"
  const std::string& metrics_address() const { return metrics_; }  // "" with metrics off
  pid_t pid() const { return pid_; }

  // Sends a signal (SIGTERM, SIGKILL, SIGSTOP ...).
  void Signal(int signal) const;
  // Waits up to timeout_s for the process to exit; its exit code, -signal when a signal ended
  // it, or DEADLINE_EXCEEDED.
  absl::StatusOr<int> Wait(double timeout_s);

 private:
  ServiceProcess() = default;
  pid_t pid_ = -1;
  bool reaped_ = false;
  int stdout_fd_ = -1;
  std::thread drain_;
  std::string address_;
  std::string metrics_;
};

}  // namespace vrc::testing
