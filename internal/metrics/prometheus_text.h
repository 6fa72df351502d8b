// Reading the Prometheus text exposition format (a /metrics page): a histogram's buckets and a
// plain sample's value, for benches that scrape a service before and after a run.
//
// Thread-safety: pure functions of their arguments.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "internal/statistics/statistics.h"

namespace vrc::metrics {

// The histogram `name` (without the _bucket suffix, its buckets labelled with `le` alone) in
// Prometheus text exposition `text`; count and sum 0 when their lines are missing. NOT_FOUND
// naming it when the text has no bucket of it.
absl::StatusOr<statistics::BucketHistogram> ParseHistogram(const std::string& text,
                                                           const std::string& name);
// The value of the sample `name` (a counter or gauge without labels). NOT_FOUND naming it.
absl::StatusOr<double> ParseSample(const std::string& text, const std::string& name);

}  // namespace vrc::metrics
