// CPU time used by other processes and by the whole machine, read from Linux's /proc, for
// figures of how the cores were shared during a measurement (this process's own CPU time:
// common/cpu_clock.h).
//
// Thread-safety: the functions share no state.
#pragma once

#include <sys/types.h>

#include "absl/status/statusor.h"

namespace vrc::process {

// CPU seconds (user + system, all threads) process `pid` has used, from /proc/PID/stat.
// NOT_FOUND naming the pid when it is gone (or was never there); INTERNAL when the file does
// not parse.
absl::StatusOr<double> ProcessCpuSeconds(pid_t pid);

// Busy and total CPU seconds of the whole machine since boot (all cores added), from the "cpu"
// line of /proc/stat: total counts user nice system idle iowait irq softirq steal, busy the same
// but idle and iowait.
struct MachineCpu {
  double busy_s = 0, total_s = 0;
};
// INTERNAL when /proc/stat cannot be read or has no "cpu" line.
absl::StatusOr<MachineCpu> ReadMachineCpu();

}  // namespace vrc::process
