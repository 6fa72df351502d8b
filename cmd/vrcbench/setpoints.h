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

// One Prometheus histogram as scraped: cumulative counts per upper bound `le` (s), the last
// bound +infinity.
struct ScrapedHistogram {
  std::vector<double> le;
  std::vector<double> cumulative;
  double count = 0, sum = 0;
};

// The histogram `name` (without the _bucket suffix) in Prometheus text exposition `text`.
// NOT_FOUND naming it when the text has no bucket of it.
absl::StatusOr<ScrapedHistogram> ParseHistogram(const std::string& text, const std::string& name);
// The value of the sample `name` (a counter or gauge without labels). NOT_FOUND naming it.
absl::StatusOr<double> ParseSample(const std::string& text, const std::string& name);
// after - before, bucket by bucket (the observations between two scrapes). INVALID_ARGUMENT when
// the bucket layouts differ.
absl::StatusOr<ScrapedHistogram> Difference(const ScrapedHistogram& after,
                                            const ScrapedHistogram& before);

// Quantile q (0..1) estimated from the buckets as Prometheus' histogram_quantile does (linear
// within the bucket holding the rank; the lower bound when it falls in the +Inf bucket). 0 for an
// empty histogram.
double BucketQuantile(const ScrapedHistogram& h, double q);
// The smallest bucket bound at or above every observation (+infinity when some fell in the
// +Inf bucket; 0 when empty): an upper bound of the maximum, not the maximum itself.
double BucketMaxBound(const ScrapedHistogram& h);

// `vrcbench setpoints [flags]`; the process exit code (0 ok, 1 a run failed, 2 bad usage).
int Setpoints(const std::vector<std::string>& args);

}  // namespace vrc::bench
