// Helpers shared by the fuzz targets (tests/fuzz): a private temporary directory for the parsers
// that read files, and the text of an input.
//
// Thread-safety: libFuzzer runs one input at a time; these are not for concurrent use.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "internal/model/robot_model.h"

namespace vrc::fuzz {

// An ASCII STL of one triangle, for the mesh paths of URDFs and scenes.
inline constexpr char kSmallStl[] =
    "solid part\n"
    " facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 0.1 0 0\n   vertex 0 0.1 0\n"
    "  endloop\n endfacet\n"
    "endsolid part\n";

// A directory made once per process under $TMPDIR (or /tmp), removed at exit. Aborts when it
// cannot be made (the target would test nothing).
const std::string& TempDir();

// Writes `content` to TempDir()/name (replacing it) and returns the path. Aborts on failure.
std::string WriteTempFile(const std::string& name, const std::string& content);

inline std::string AsText(const uint8_t* data, size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

// With VRC_FUZZ_VERBOSE set in the environment, prints "what: status" to stderr (to see what a
// seed reaches: fuzz_TARGET corpus/TARGET/seed_x). Silent otherwise.
void Report(absl::string_view what, const absl::Status& status);

// What a caller does with a model that loaded: its configuration check, link and end-effector
// poses and Jacobian at the middle of the limits, its named configurations.
void ExerciseModel(const model::RobotModel& model);

}  // namespace vrc::fuzz
