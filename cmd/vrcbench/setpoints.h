// vrcbench setpoints: the machine box latency bench. Starts `machinebox --can virtual` once per
// cycle time, streams a smooth motion to it (StreamSetpoints, one setpoint per cycle, paced by
// the box's feedback: on the feedback of cycle c the client sends the setpoint of cycle c + L,
// L = max(1, round(--lead-ms / cycle)), so the queueing latency is about L cycles by
// construction) and reports the box's own figures, scraped from its /metrics histograms before
// and after the stream (setpoint transport and queueing latency, cycle jitter and period, missed
// cycles) beside what the client saw in the feedback (late setpoints, stalled cycles,
// send-to-feedback round trip). The histograms' 1-2-5 buckets make p50/p99 coarse (interpolated
// within a bucket) and the maximum only a bucket bound; their means are exact.
//
// Thread-safety: everything here is single-threaded.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace vrc::bench {

// `vrcbench setpoints [flags]`; the process exit code (0 ok, 1 a run failed, 2 bad usage).
int Setpoints(const std::vector<std::string>& args);

}  // namespace vrc::bench
