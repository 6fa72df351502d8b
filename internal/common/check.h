// VRC_CHECK(cond) << "message": aborts loudly when a broken invariant is found. For programming
// errors only; bad input is reported with absl::Status instead. (Debian 12's Abseil predates
// absl/log, so this is the one piece of it we write ourselves.)
#pragma once

#include <sstream>

namespace vrc::internal {

class CheckFailure {
 public:
  CheckFailure(const char* file, int line, const char* condition);
  [[noreturn]] ~CheckFailure();
  std::ostream& stream() { return stream_; }

 private:
  std::ostringstream stream_;
};

// Lets `VRC_CHECK(x) << ...` be a single expression of type void.
struct Voidify {
  void operator&(std::ostream&) {}
};

}  // namespace vrc::internal

#define VRC_CHECK(condition)                 \
  (condition) ? (void)0                      \
              : ::vrc::internal::Voidify() & \
                    ::vrc::internal::CheckFailure(__FILE__, __LINE__, #condition).stream()
