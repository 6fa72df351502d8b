#include "internal/testing/test_robots.h"

#include <filesystem>
#include <utility>

#include "absl/strings/str_cat.h"
#include "internal/common/check.h"

namespace vrc::testing {

std::string PlanarArmUrdf(int num_links) {
  std::string xml = "<robot name=\"planar" + std::to_string(num_links) + "\">\n";
  xml += "  <link name=\"base_link\"/>\n";
  std::string parent = "base_link";
  for (int i = 1; i <= num_links; ++i) {
    const std::string link = absl::StrCat("link_", i);
    absl::StrAppend(&xml, "  <joint name=\"j", i, "\" type=\"revolute\">\n", "    <parent link=\"",
                    parent, "\"/><child link=\"", link, "\"/>\n", "    <origin xyz=\"",
                    i == 1 ? 0.0 : 0.4, " 0 0\" rpy=\"0 0 0\"/><axis xyz=\"0 0 1\"/>\n",
                    "    <limit lower=\"-3\" upper=\"3\" effort=\"10\" velocity=\"1\"/>\n",
                    "  </joint>\n", "  <link name=\"", link, "\"><collision>",
                    "<origin xyz=\"0.2 0 0\"/><geometry><box size=\"0.4 0.05 0.05\"/></geometry>",
                    "</collision></link>\n");
    parent = link;
  }
  xml += "</robot>\n";
  return xml;
}

model::RobotModel TwoLinkArm() {
  model::LoadOptions load;
  load.X_TipE = Eigen::Translation3d(0.4, 0, 0);
  absl::StatusOr<model::RobotModel> robot =
      model::RobotModel::LoadUrdfString(PlanarArmUrdf(2), "/tmp", load);
  VRC_CHECK(robot.ok()) << robot.status();
  return *std::move(robot);
}

scene::Scene PillarInFront() {
  scene::Scene scene;
  scene.objects.push_back(scene::Object{
      "pillar", geometry::Geometry{geometry::Box{Eigen::Vector3d(0.1, 0.1, 0.3)},
                                   Eigen::Isometry3d(Eigen::Translation3d(0.6, 0, 0))}});
  return scene;
}

scene::Scenario PickPlaceScenario() {
  absl::StatusOr<scene::Scenario> scenario =
      scene::LoadScenarioFile(std::string(VRC_BINARY_DIR) + "/share/vrc/scenarios/pick-place.yaml");
  VRC_CHECK(scenario.ok()) << scenario.status();
  return *std::move(scenario);
}

std::unique_ptr<model::RobotModel> PickPlaceRobot(const scene::Scenario& scenario) {
  model::LoadOptions load;
  load.tip_link = scenario.tip_link;
  load.X_TipE = scenario.X_TipE;
  absl::StatusOr<model::RobotModel> robot =
      model::RobotModel::LoadUrdfFile(scenario.robot_urdf, load);
  VRC_CHECK(robot.ok()) << robot.status();
  return std::make_unique<model::RobotModel>(*std::move(robot));
}

std::string PandaRobotsDir() { return std::string(VRC_SOURCE_DIR) + "/../shared/robots"; }
std::string PandaUrdfPath() {
  return PandaRobotsDir() + "/moveit_resources_panda_description/urdf/panda.urdf";
}
std::string PandaSrdfPath() {
  return PandaRobotsDir() + "/moveit_resources_panda_moveit_config/config/panda.srdf";
}
std::string MotionBenchMakerPandaDir() {
  return std::string(VRC_SOURCE_DIR) + "/../shared/benchmarks/motionbenchmaker/panda";
}
bool HavePanda() { return std::filesystem::is_regular_file(PandaUrdfPath()); }

absl::StatusOr<model::RobotModel> LoadPanda(const std::string& group,
                                            std::map<std::string, double> held) {
  model::LoadOptions options;
  options.package_paths = {PandaRobotsDir()};
  options.srdf_path = PandaSrdfPath();
  options.group = group;
  options.held_positions = std::move(held);
  return model::RobotModel::LoadUrdfFile(PandaUrdfPath(), options);
}

}  // namespace vrc::testing
