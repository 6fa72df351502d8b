// Small robots built from URDF text for unit tests across libraries.
#pragma once

#include <map>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "internal/model/robot_model.h"
#include "internal/scene/scenario.h"
#include "internal/scene/scene.h"

namespace vrc::testing {

// A planar arm of `num_links` box links (each 0.4 m long along x, 0.05 m square section) joined by
// revolute joints about z; joint i sits at the end of link i-1; joint limits [-3, 3] rad.
// Link names link_1..link_n, joints j1..jn; base_link has no geometry.
std::string PlanarArmUrdf(int num_links);

// PlanarArmUrdf(2) with the TCP at the tip of link_2 (whose frame sits at the elbow), so that an
// end-effector metric sees both joints. Aborts if it does not load.
model::RobotModel TwoLinkArm();
// The bundled Pick & Place scenario as this build tree lays it out
// (BUILD/share/vrc/scenarios/pick-place.yaml), and its robot with the scenario's tip link and TCP.
// Abort if they do not load.
scene::Scenario PickPlaceScenario();
std::unique_ptr<model::RobotModel> PickPlaceRobot(const scene::Scenario& scenario);

// A 0.1 x 0.1 x 0.3 m pillar 0.6 m in front of TwoLinkArm: the straight joint move from
// (-0.8, 0.3) to (0.8, -0.3) hits it.
scene::Scene PillarInFront();

// MoveIt's Panda as ../shared/robots (beside the source tree) holds it: the directory (also the
// --package-path), the URDF and the SRDF; HavePanda() says whether the URDF is there (tests skip
// without it).
std::string PandaRobotsDir();
std::string PandaUrdfPath();
std::string PandaSrdfPath();
bool HavePanda();
// MotionBenchMaker's Panda problems (../shared/benchmarks/motionbenchmaker/panda beside the
// source tree): one folder per family, sceneNNNN.yaml + requestNNNN.yaml.
std::string MotionBenchMakerPandaDir();

// The Panda loaded with its SRDF, planning `group`, the other joints held at `held` (see
// model::LoadOptions::held_positions).
absl::StatusOr<model::RobotModel> LoadPanda(const std::string& group = "panda_arm",
                                            std::map<std::string, double> held = {});

}  // namespace vrc::testing
