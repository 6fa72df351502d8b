// Client-supplied text in an error message: at most a bounded prefix of it, so that a client that
// sends a hash or a name of any length gets a status of bounded size back (an echo past gRPC's
// 8 KB metadata limit would reach the client as a transport error instead of the status).
#pragma once

#include <cstddef>
#include <string>

#include "absl/strings/string_view.h"

namespace vrc {

// The longest client text an error message quotes whole: a SHA-256 hash in hex (64) fits.
inline constexpr size_t kMaxQuotedBytes = 80;

// `text` when it has at most max_bytes bytes; else its first max_bytes bytes (cut at a UTF-8
// character boundary) followed by "... (N bytes)". An empty text is "(empty)".
std::string QuoteClientText(absl::string_view text, size_t max_bytes = kMaxQuotedBytes);

// `message` cut the same way to at most max_bytes (plus the suffix): what the RPC edge sends as a
// status message.
std::string BoundMessage(absl::string_view message, size_t max_bytes);

}  // namespace vrc
