// Scenario YAML (scene::LoadScenarioFile): the input is written to a scenario file in a private
// temporary directory beside a robot file ("robot.urdf", only checked for existence), a scene
// ("scene.yaml", one box) and a small STL ("part.stl"), so that the relative paths a scenario
// names can resolve. A scenario that loads has its constraint evaluated at the identity.
#include <cstddef>
#include <cstdint>

#include "internal/scene/scenario.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool initialized = [] {
    vrc::fuzz::WriteTempFile("part.stl", vrc::fuzz::kSmallStl);
    vrc::fuzz::WriteTempFile("robot.urdf", "<robot name=\"r\"/>\n");
    vrc::fuzz::WriteTempFile("scene.yaml",
                             "objects:\n  - {name: b, type: box, size: [0.1, 0.1, 0.1]}\n");
    return true;
  }();
  (void)initialized;
  const std::string path = vrc::fuzz::WriteTempFile("scenario.yaml", vrc::fuzz::AsText(data, size));
  absl::StatusOr<vrc::scene::Scenario> scenario = vrc::scene::LoadScenarioFile(path);
  if (!scenario.ok()) return 0;
  (void)vrc::scene::HorizontalDeviation(scenario->horizontal, Eigen::Matrix3d::Identity());
  (void)vrc::scene::SatisfiesHorizontal(scenario->horizontal, Eigen::Matrix3d::Identity());
  return 0;
}
