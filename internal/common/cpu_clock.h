// CPU time of this process, for the paper's "process time" column (time the planning process
// spent on the processor, as opposed to real time).
#pragma once

namespace vrc {

// Seconds of CPU time used by this process so far (all threads), CLOCK_PROCESS_CPUTIME_ID.
double ProcessCpuSeconds();

}  // namespace vrc
