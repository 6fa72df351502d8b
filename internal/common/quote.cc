#include "internal/common/quote.h"

#include "absl/strings/str_cat.h"

namespace vrc {
namespace {

// The longest prefix of `text` of at most max_bytes that does not end inside a UTF-8 sequence.
absl::string_view Prefix(absl::string_view text, size_t max_bytes) {
  size_t end = max_bytes;
  // Back up over continuation bytes (10xxxxxx) to the start of the character that was cut.
  while (end > 0 && (static_cast<unsigned char>(text[end]) & 0xC0) == 0x80) --end;
  return text.substr(0, end);
}

}  // namespace

std::string BoundMessage(absl::string_view message, size_t max_bytes) {
  if (message.size() <= max_bytes) return std::string(message);
  return absl::StrCat(Prefix(message, max_bytes), "... (", message.size(), " bytes)");
}

std::string QuoteClientText(absl::string_view text, size_t max_bytes) {
  if (text.empty()) return "(empty)";
  return BoundMessage(text, max_bytes);
}

}  // namespace vrc
