#include "internal/process/cpu_usage.h"

#include <unistd.h>

#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace vrc::process {

absl::StatusOr<double> ProcessCpuSeconds(pid_t pid) {
  std::ifstream in(absl::StrCat("/proc/", pid, "/stat"));
  if (!in) return absl::NotFoundError(absl::StrCat("no process ", pid, " (/proc/", pid, "/stat)"));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // The command name in parentheses may hold spaces and parentheses: the fields start after the
  // last ')'.
  const size_t close_paren = text.rfind(')');
  if (close_paren == std::string::npos || close_paren + 2 > text.size()) {
    return absl::InternalError(absl::StrCat("/proc/", pid, "/stat does not parse: '", text, "'"));
  }
  // After "pid (comm) " come the fields from 3 (state) on; utime and stime are fields 14 and 15.
  std::vector<std::string> fields =
      absl::StrSplit(text.substr(close_paren + 2), ' ', absl::SkipEmpty());
  double utime = 0, stime = 0;
  if (fields.size() < 13 || !absl::SimpleAtod(fields[11], &utime) ||
      !absl::SimpleAtod(fields[12], &stime)) {
    return absl::InternalError(absl::StrCat("/proc/", pid, "/stat does not parse: '", text, "'"));
  }
  return (utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

absl::StatusOr<MachineCpu> ReadMachineCpu() {
  std::ifstream in("/proc/stat");
  std::string line;
  if (!std::getline(in, line)) return absl::InternalError("cannot read /proc/stat");
  std::vector<std::string> f = absl::StrSplit(line, ' ', absl::SkipEmpty());
  if (f.empty() || f[0] != "cpu") {
    return absl::InternalError(absl::StrCat("/proc/stat starts with '", line, "', not 'cpu'"));
  }
  MachineCpu m;
  const double tick = static_cast<double>(sysconf(_SC_CLK_TCK));
  for (size_t i = 1; i < f.size() && i <= 8; ++i) {
    double v = 0;
    if (!absl::SimpleAtod(f[i], &v)) continue;
    m.total_s += v / tick;
    if (i != 4 && i != 5) m.busy_s += v / tick;  // fields 4 and 5: idle and iowait
  }
  return m;
}

}  // namespace vrc::process
