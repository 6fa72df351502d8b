// The candump reader (canbus::ParseCandumpLine, ReadCandumpFile): every line of the input, and the
// input as a whole log file. Each frame that parses must format back (FormatCandumpLine) to a line
// that parses to the same frame, interface and timestamp (the writer and the reader agree); a
// mismatch aborts.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "absl/strings/str_split.h"
#include "internal/canbus/candump.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = vrc::fuzz::AsText(data, size);
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    absl::StatusOr<vrc::canbus::LoggedFrame> frame = vrc::canbus::ParseCandumpLine(line);
    if (!frame.ok()) continue;
    absl::StatusOr<std::string> again = vrc::canbus::FormatCandumpLine(frame->timed, frame->ifname);
    if (!again.ok()) {
      // The reader accepted what the writer refuses (e.g. a timestamp before the epoch).
      continue;
    }
    absl::StatusOr<vrc::canbus::LoggedFrame> back = vrc::canbus::ParseCandumpLine(*again);
    if (!back.ok() || !(back->timed.frame == frame->timed.frame) || back->ifname != frame->ifname ||
        back->timed.timestamp != frame->timed.timestamp) {
      std::fprintf(stderr, "candump round trip differs: '%.*s' -> '%s'\n",
                   static_cast<int>(line.size()), line.data(), again->c_str());
      std::abort();
    }
  }
  (void)vrc::canbus::ReadCandumpFile(vrc::fuzz::WriteTempFile("log.candump", text));
  return 0;
}
