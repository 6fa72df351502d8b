// MoveIt's PlanningScene and MotionPlanRequest YAML (scene::ParseMoveItScene,
// ParseMoveItRequest). Input: scene YAML, optionally followed by a line "--- request ---" and the
// request YAML. When both parse, the start state is merged (StartJointValues) and split for a
// three-joint planar arm (SplitJointValues, joints j1..j3), and the scene's allowed-collision
// entries are queried, as `hmi plan --moveit-scene --moveit-request` does.
#include <cstddef>
#include <cstdint>

#include "internal/model/robot_model.h"
#include "internal/scene/moveit_scene.h"
#include "internal/testing/test_robots.h"
#include "tests/fuzz/fuzz_util.h"

namespace {

constexpr char kRequestSeparator[] = "\n--- request ---\n";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const vrc::model::RobotModel* arm = [] {
    absl::StatusOr<vrc::model::RobotModel> model = vrc::model::RobotModel::LoadUrdfString(
        vrc::testing::PlanarArmUrdf(3), vrc::fuzz::TempDir());
    if (!model.ok()) std::abort();
    return new vrc::model::RobotModel(*std::move(model));
  }();
  std::string scene_text = vrc::fuzz::AsText(data, size);
  std::string request_text;
  if (const size_t at = scene_text.find(kRequestSeparator); at != std::string::npos) {
    request_text = scene_text.substr(at + sizeof(kRequestSeparator) - 1);
    scene_text.resize(at);
  }
  absl::StatusOr<vrc::scene::MoveItScene> scene = vrc::scene::ParseMoveItScene(scene_text, "fuzz");
  absl::StatusOr<vrc::scene::MoveItRequest> request =
      vrc::scene::ParseMoveItRequest(request_text, "fuzz");
  if (scene.ok()) {
    (void)vrc::scene::IsCollisionAllowed(scene->allowed_collisions, "link_1", "link_2");
    (void)vrc::scene::SplitJointValues(*arm, scene->joint_positions, "scene");
  }
  if (scene.ok() && request.ok()) {
    const vrc::scene::JointValues start = vrc::scene::StartJointValues(*scene, *request);
    (void)vrc::scene::SplitJointValues(*arm, start, "start_state");
    for (const vrc::scene::MoveItGoal& goal : request->goals) {
      (void)vrc::scene::SplitJointValues(*arm, goal.joint_positions, "goal");
    }
  }
  return 0;
}
