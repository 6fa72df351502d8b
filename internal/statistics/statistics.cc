#include "internal/statistics/statistics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"

namespace vrc::statistics {

MeanSd MeanAndSd(absl::Span<const double> samples) {
  MeanSd out;
  if (samples.empty()) return out;
  for (double x : samples) out.mean += x;
  out.mean /= static_cast<double>(samples.size());
  if (samples.size() > 1) {
    for (double x : samples) out.sd += (x - out.mean) * (x - out.mean);
    out.sd = std::sqrt(out.sd / static_cast<double>(samples.size() - 1));
  }
  return out;
}

double Median(absl::Span<const double> samples) {
  if (samples.empty()) return 0;
  std::vector<double> v(samples.begin(), samples.end());
  std::sort(v.begin(), v.end());
  const size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

double NearestRankQuantile(absl::Span<const double> samples, double q) {
  if (samples.empty()) return 0;
  std::vector<double> v(samples.begin(), samples.end());
  std::sort(v.begin(), v.end());
  const double rank = std::ceil(q * static_cast<double>(v.size()));
  const size_t k = static_cast<size_t>(std::max(1.0, rank)) - 1;
  return v[std::min(k, v.size() - 1)];
}

absl::StatusOr<BucketHistogram> Difference(const BucketHistogram& after,
                                           const BucketHistogram& before) {
  if (after.le != before.le) {
    return absl::InvalidArgumentError(absl::StrCat("bucket layouts differ: ", after.le.size(),
                                                   " and ", before.le.size(), " bounds"));
  }
  BucketHistogram d = after;
  for (size_t i = 0; i < d.cumulative.size(); ++i) d.cumulative[i] -= before.cumulative[i];
  d.count -= before.count;
  d.sum -= before.sum;
  return d;
}

double BucketQuantile(const BucketHistogram& h, double q) {
  if (h.cumulative.empty() || h.cumulative.back() <= 0) return 0;
  const double rank = q * h.cumulative.back();
  for (size_t i = 0; i < h.le.size(); ++i) {
    if (h.cumulative[i] < rank) continue;
    const double lower = i == 0 ? 0.0 : h.le[i - 1];
    if (std::isinf(h.le[i])) return lower;
    const double below = i == 0 ? 0.0 : h.cumulative[i - 1];
    const double in_bucket = h.cumulative[i] - below;
    if (in_bucket <= 0) return h.le[i];
    return lower + (h.le[i] - lower) * (rank - below) / in_bucket;
  }
  return h.le.back();
}

double BucketMaxBound(const BucketHistogram& h) {
  if (h.cumulative.empty() || h.cumulative.back() <= 0) return 0;
  for (size_t i = 0; i < h.le.size(); ++i) {
    if (h.cumulative[i] >= h.cumulative.back()) return h.le[i];
  }
  return std::numeric_limits<double>::infinity();
}

}  // namespace vrc::statistics
