// Scene YAML (scene::ParseScene): objects, attached objects, poses and shapes, mesh files
// resolving in a private temporary directory holding one small STL ("part.stl"). A scene that
// parses is hashed and its triangles counted, as collisiond and the planner do.
#include <cstddef>
#include <cstdint>

#include "internal/scene/scene.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string* base = [] {
    vrc::fuzz::WriteTempFile("part.stl", vrc::fuzz::kSmallStl);
    return &vrc::fuzz::TempDir();
  }();
  absl::StatusOr<vrc::scene::Scene> scene =
      vrc::scene::ParseScene(vrc::fuzz::AsText(data, size), *base);
  if (!scene.ok()) return 0;
  (void)vrc::scene::SceneHash(*scene);
  (void)vrc::scene::TriangleCount(*scene);
  return 0;
}
