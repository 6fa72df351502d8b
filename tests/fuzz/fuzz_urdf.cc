// URDF loading from a string (model::RobotModel::LoadUrdfString): the XML, its joints, limits,
// geometry, chain selection and, when the input carries one, an SRDF applied to it. Relative mesh
// paths resolve in a private temporary directory holding one small STL ("part.stl") and a
// joint_limits.yaml naming j1. Input: URDF text, optionally followed by a line "--- srdf ---" and
// the SRDF text (written to a file, LoadOptions::srdf_path). A model that loads is exercised
// (fuzz_util.h's ExerciseModel).
#include <cstddef>
#include <cstdint>

#include "internal/model/robot_model.h"
#include "tests/fuzz/fuzz_util.h"

namespace {

constexpr char kJointLimits[] =
    "joint_limits:\n"
    "  j1: {has_velocity_limits: true, max_velocity: 1.5, has_acceleration_limits: true,"
    " max_acceleration: 3}\n";

constexpr char kSrdfSeparator[] = "\n--- srdf ---\n";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string* base = [] {
    vrc::fuzz::WriteTempFile("part.stl", vrc::fuzz::kSmallStl);
    vrc::fuzz::WriteTempFile("joint_limits.yaml", kJointLimits);
    return &vrc::fuzz::TempDir();
  }();
  std::string urdf = vrc::fuzz::AsText(data, size);
  vrc::model::LoadOptions options;
  if (const size_t at = urdf.find(kSrdfSeparator); at != std::string::npos) {
    options.srdf_path =
        vrc::fuzz::WriteTempFile("robot.srdf", urdf.substr(at + sizeof(kSrdfSeparator) - 1));
    urdf.resize(at);
  }
  absl::StatusOr<vrc::model::RobotModel> model =
      vrc::model::RobotModel::LoadUrdfString(urdf, *base, options);
  if (model.ok()) vrc::fuzz::ExerciseModel(*model);
  return 0;
}
