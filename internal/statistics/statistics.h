// Summary statistics of measured samples and of cumulative-bucket histograms, shared by the
// benches: mean and sample standard deviation, median, nearest-rank quantiles of exact samples,
// and Prometheus-style quantile estimates from a histogram's buckets.
//
// Thread-safety: pure functions of their arguments.
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "absl/types/span.h"

namespace vrc::statistics {

struct MeanSd {
  double mean = 0;
  double sd = 0;  // sample standard deviation (n - 1 in the denominator)
};
// Mean and sample standard deviation of `samples`; {0, 0} when empty, sd 0 for one sample.
MeanSd MeanAndSd(absl::Span<const double> samples);

// The middle sample, or the mean of the two middle ones for an even count; 0 when empty.
double Median(absl::Span<const double> samples);

// Nearest-rank quantile q (0..1) of exact samples: the ceil(q n)-th smallest (the smallest for
// q <= 0, the largest for q >= 1); 0 when empty.
double NearestRankQuantile(absl::Span<const double> samples, double q);

// A histogram as Prometheus keeps it: cumulative counts per upper bound `le` (ascending, the last
// bound +infinity), the number of observations and their sum.
struct BucketHistogram {
  std::vector<double> le;
  std::vector<double> cumulative;
  double count = 0, sum = 0;
};

// after - before, bucket by bucket (the observations between two readings of one histogram).
// INVALID_ARGUMENT naming both layouts' sizes when the bucket bounds differ.
absl::StatusOr<BucketHistogram> Difference(const BucketHistogram& after,
                                           const BucketHistogram& before);

// Quantile q (0..1) estimated from the buckets as Prometheus' histogram_quantile does (linear
// within the bucket holding the rank; the lower bound when it falls in the +Inf bucket). 0 for an
// empty histogram.
double BucketQuantile(const BucketHistogram& h, double q);

// The smallest bucket bound at or above every observation (+infinity when some fell in the
// +Inf bucket; 0 when empty): an upper bound of the maximum, not the maximum itself.
double BucketMaxBound(const BucketHistogram& h);

}  // namespace vrc::statistics
