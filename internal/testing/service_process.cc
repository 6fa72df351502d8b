#include "internal/testing/service_process.h"

#include <fstream>
#include <sstream>

namespace vrc::testing {

std::string Bin(const std::string& name) { return std::string(VRC_BINARY_DIR) + "/bin/" + name; }

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace vrc::testing
