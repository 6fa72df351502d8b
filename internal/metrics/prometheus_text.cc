#include "internal/metrics/prometheus_text.h"

#include <limits>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace vrc::metrics {
namespace {

// "name{le=\"0.001\"} 12" -> le and value; false for other lines.
bool ParseBucketLine(absl::string_view line, absl::string_view prefix, double* le, double* value) {
  if (!absl::ConsumePrefix(&line, prefix)) return false;
  const size_t close = line.find("\"}");
  if (close == absl::string_view::npos) return false;
  const absl::string_view bound = line.substr(0, close);
  if (bound == "+Inf") {
    *le = std::numeric_limits<double>::infinity();
  } else if (!absl::SimpleAtod(bound, le)) {
    return false;
  }
  return absl::SimpleAtod(absl::StripAsciiWhitespace(line.substr(close + 2)), value);
}

}  // namespace

absl::StatusOr<statistics::BucketHistogram> ParseHistogram(const std::string& text,
                                                           const std::string& name) {
  statistics::BucketHistogram h;
  const std::string bucket = absl::StrCat(name, "_bucket{le=\"");
  const std::string count = absl::StrCat(name, "_count ");
  const std::string sum = absl::StrCat(name, "_sum ");
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    double le = 0, value = 0;
    if (ParseBucketLine(line, bucket, &le, &value)) {
      h.le.push_back(le);
      h.cumulative.push_back(value);
    } else if (absl::ConsumePrefix(&line, count)) {
      (void)absl::SimpleAtod(absl::StripAsciiWhitespace(line), &h.count);
    } else if (absl::ConsumePrefix(&line, sum)) {
      (void)absl::SimpleAtod(absl::StripAsciiWhitespace(line), &h.sum);
    }
  }
  if (h.le.empty())
    return absl::NotFoundError(absl::StrCat("no histogram '", name, "' in /metrics"));
  return h;
}

absl::StatusOr<double> ParseSample(const std::string& text, const std::string& name) {
  const std::string prefix = absl::StrCat(name, " ");
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    double value = 0;
    if (absl::ConsumePrefix(&line, prefix) &&
        absl::SimpleAtod(absl::StripAsciiWhitespace(line), &value)) {
      return value;
    }
  }
  return absl::NotFoundError(absl::StrCat("no sample '", name, "' in /metrics"));
}

}  // namespace vrc::metrics
