// Reading whole files, with the messages every loader gives.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace vrc {

// The content of a regular file. NOT_FOUND "<what> file '<path>' not found" (or "cannot be
// opened") otherwise.
absl::StatusOr<std::string> ReadTextFile(const std::string& path, absl::string_view what);

}  // namespace vrc
