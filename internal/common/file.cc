#include "internal/common/file.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"

namespace vrc {

absl::StatusOr<std::string> ReadTextFile(const std::string& path, absl::string_view what) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return absl::NotFoundError(absl::StrCat(what, " file '", path, "' not found"));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(what, " file '", path, "' cannot be opened"));
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace vrc
