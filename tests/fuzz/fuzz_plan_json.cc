// The plan file `hmi execute` reads (cli::ParsePlanTrajectory): JSON from `hmi plan --out` or
// anyone else.
#include <cstddef>
#include <cstdint>

#include "internal/cli/plan_json.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)vrc::cli::ParsePlanTrajectory(vrc::fuzz::AsText(data, size), "fuzz.json");
  return 0;
}
