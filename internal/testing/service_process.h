// What the cross-service tests use to run the programs of this build tree: their paths (Bin),
// the launcher of vrc::process under the names the tests know, and a whole-file read.
//
// Thread-safety: see process/child_process.h; Bin and ReadFile share no state.
#pragma once

#include <sys/types.h>

#include <string>

#include "internal/process/child_process.h"

namespace vrc::testing {

// A server started as a real child process: waits for its "listening on" (and "metrics on")
// lines and kills it when destroyed; its stderr is the test log.
using ServiceProcess = process::ChildProcess;
using process::Exec;
using process::ExecResult;

// A program of this build tree: BUILD_DIR/bin/NAME.
std::string Bin(const std::string& name);

// The whole content of a file; "" when it cannot be read.
std::string ReadFile(const std::string& path);

// A /proc/PID/status field in kB ("VmRSS", "VmHWM"); -1 when absent or unreadable.
long ProcStatusKb(pid_t pid, const std::string& field);

}  // namespace vrc::testing
