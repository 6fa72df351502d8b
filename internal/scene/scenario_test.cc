#include "internal/scene/scenario.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "absl/status/status.h"

namespace vrc::scene {
namespace {

using ::testing::HasSubstr;

class ScenarioTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("vrc_scenario_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_ / "robots");
    std::filesystem::create_directories(dir_ / "scenes");
    std::filesystem::create_directories(dir_ / "scenarios");
    Write("robots/arm.urdf", "<robot name='arm'/>");
    Write("scenes/ws.yaml",
          "objects: [{name: wall, type: box, size: [0.1, 1, 1]}]\n"
          "attached: [{name: load, link: tool, type: box, size: [0.1, 0.1, 0.1]}]\n");
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::string Write(const std::string& relative, const std::string& text) {
    const std::filesystem::path path = dir_ / relative;
    std::ofstream out(path);
    out << text;
    return path.string();
  }

  // A valid scenario with `extra` appended (later keys of the same name are errors in YAML, so
  // tests that change a field write the whole text instead).
  static std::string Valid(const std::string& extra = "") {
    return "name: demo\n"
           "robot: ../robots/arm.urdf\n"
           "scene: ../scenes/ws.yaml\n"
           "tip_link: tool\n"
           "tcp: {xyz: [0, 0, 0.1], rpy: [3.141592653589793, 0, 0]}\n"
           "start_joints: [0, 0.5, 1, 0, 1.6, 0]\n"
           "goal_joints: [3, 0.5, 1, 0, 1.6, 0]\n"
           "horizontal_constraint: {tool_axis: [0, 0, 2], tolerance_deg: 10}\n" +
           extra;
  }

  absl::StatusOr<Scenario> Load(const std::string& text) {
    return LoadScenarioFile(Write("scenarios/s.yaml", text));
  }

  std::filesystem::path dir_;
};

TEST_F(ScenarioTest, LoadsEveryField) {
  absl::StatusOr<Scenario> scenario = Load(Valid());
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  EXPECT_EQ(scenario->name, "demo");
  EXPECT_EQ(scenario->robot_urdf, (dir_ / "robots" / "arm.urdf").lexically_normal().string());
  EXPECT_EQ(scenario->scene_file, (dir_ / "scenes" / "ws.yaml").lexically_normal().string());
  EXPECT_TRUE(std::filesystem::path(scenario->robot_urdf).is_absolute());
  ASSERT_EQ(scenario->scene.objects.size(), 1u);
  EXPECT_EQ(scenario->scene.objects[0].name, "wall");
  ASSERT_EQ(scenario->scene.attached.size(), 1u);
  EXPECT_EQ(scenario->tip_link, "tool");
  EXPECT_TRUE(scenario->X_TipE.translation().isApprox(Eigen::Vector3d(0, 0, 0.1)));
  // rpy = (pi, 0, 0) flips z.
  EXPECT_TRUE((scenario->X_TipE.linear() * Eigen::Vector3d::UnitZ())
                  .isApprox(-Eigen::Vector3d::UnitZ(), 1e-12));
  ASSERT_EQ(scenario->q_start.size(), 6);
  ASSERT_EQ(scenario->q_goal.size(), 6);
  EXPECT_DOUBLE_EQ(scenario->q_start[4], 1.6);
  EXPECT_DOUBLE_EQ(scenario->q_goal[0], 3);
  EXPECT_TRUE(scenario->horizontal.enabled);
  EXPECT_TRUE(scenario->horizontal.tool_axis_E.isApprox(Eigen::Vector3d::UnitZ()));  // normalised
  EXPECT_NEAR(scenario->horizontal.tolerance_rad, 10 * M_PI / 180, 1e-12);
}

TEST_F(ScenarioTest, OptionalFieldsDefault) {
  absl::StatusOr<Scenario> scenario =
      Load("name: bare\nrobot: ../robots/arm.urdf\nstart_joints: [0]\ngoal_joints: [1]\n");
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  EXPECT_TRUE(scenario->scene_file.empty());
  EXPECT_TRUE(scenario->scene.objects.empty());
  EXPECT_TRUE(scenario->tip_link.empty());
  EXPECT_TRUE(scenario->X_TipE.isApprox(Eigen::Isometry3d::Identity()));
  EXPECT_FALSE(scenario->horizontal.enabled);
}

TEST_F(ScenarioTest, ConstraintCanBeWrittenDisabled) {
  absl::StatusOr<Scenario> scenario = Load(
      "name: off\nrobot: ../robots/arm.urdf\nstart_joints: [0]\ngoal_joints: [1]\n"
      "horizontal_constraint: {enabled: false, tool_axis: [0, 0, 1], tolerance_deg: 5}\n");
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  EXPECT_FALSE(scenario->horizontal.enabled);
}

struct BadScenario {
  std::string label;
  std::string from;  // replaced in Valid() ...
  std::string to;    // ... by this
  absl::StatusCode code;
  std::string message_part;
};

class BadScenarioTest : public ScenarioTest, public ::testing::WithParamInterface<BadScenario> {};

TEST_P(BadScenarioTest, IsRejected) {
  const BadScenario& c = GetParam();
  std::string text = Valid();
  const size_t at = text.find(c.from);
  ASSERT_NE(at, std::string::npos) << c.from;
  text.replace(at, c.from.size(), c.to);
  absl::StatusOr<Scenario> scenario = Load(text);
  ASSERT_FALSE(scenario.ok()) << c.label;
  EXPECT_EQ(scenario.status().code(), c.code) << scenario.status();
  EXPECT_THAT(scenario.status().message(), HasSubstr(c.message_part)) << c.label;
}

INSTANTIATE_TEST_SUITE_P(
    Errors, BadScenarioTest,
    ::testing::Values(
        BadScenario{"missing robot file", "../robots/arm.urdf", "../robots/none.urdf",
                    absl::StatusCode::kNotFound, "robots/none.urdf' not found"},
        BadScenario{"missing scene file", "../scenes/ws.yaml", "../scenes/none.yaml",
                    absl::StatusCode::kNotFound, "scenes/none.yaml' not found"},
        BadScenario{"missing name", "name: demo\n", "", absl::StatusCode::kInvalidArgument,
                    "field 'name'"},
        BadScenario{"missing robot", "robot: ../robots/arm.urdf\n", "",
                    absl::StatusCode::kInvalidArgument, "field 'robot'"},
        BadScenario{"missing goal", "goal_joints: [3, 0.5, 1, 0, 1.6, 0]\n", "",
                    absl::StatusCode::kInvalidArgument, "field 'goal_joints'"},
        BadScenario{"length mismatch", "goal_joints: [3, 0.5, 1, 0, 1.6, 0]",
                    "goal_joints: [3, 0.5, 1, 0, 1.6]", absl::StatusCode::kInvalidArgument,
                    "has 5 entries but start_joints has 6"},
        BadScenario{"empty joints", "start_joints: [0, 0.5, 1, 0, 1.6, 0]", "start_joints: []",
                    absl::StatusCode::kInvalidArgument, "must not be empty"},
        BadScenario{"NaN joint", "start_joints: [0, 0.5,", "start_joints: [0, .nan,",
                    absl::StatusCode::kInvalidArgument, "field 'start_joints[1]' (line 6): is NaN"},
        BadScenario{"NaN tcp", "xyz: [0, 0, 0.1]", "xyz: [0, 0, .nan]",
                    absl::StatusCode::kInvalidArgument, "field 'tcp.xyz[2]'"},
        BadScenario{"zero tool axis", "tool_axis: [0, 0, 2]", "tool_axis: [0, 0, 0]",
                    absl::StatusCode::kInvalidArgument, "must not be the zero vector"},
        BadScenario{"tolerance zero", "tolerance_deg: 10", "tolerance_deg: 0",
                    absl::StatusCode::kInvalidArgument, "must be in (0, 180]"},
        BadScenario{"tolerance missing", ", tolerance_deg: 10", "",
                    absl::StatusCode::kInvalidArgument, "horizontal_constraint.tolerance_deg"},
        BadScenario{"unknown field", "tip_link: tool", "tip: tool",
                    absl::StatusCode::kInvalidArgument, "field 'tip' (line 4): unknown field"},
        BadScenario{"bad scene inside", "../scenes/ws.yaml", "../scenes/bad.yaml",
                    absl::StatusCode::kNotFound, "bad.yaml"},
        BadScenario{"malformed", "tip_link: tool\n", "tip_link: [tool\n",
                    absl::StatusCode::kInvalidArgument, "malformed YAML at line"}),
    [](const ::testing::TestParamInfo<BadScenario>& param_info) {
      std::string name;
      for (char ch : param_info.param.label) {
        name += std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
      }
      return name;
    });

TEST_F(ScenarioTest, SceneErrorsNameTheSceneFile) {
  Write("scenes/ws.yaml", "objects: [{name: wall, type: box, size: [0.1, -1, 1]}]\n");
  absl::StatusOr<Scenario> scenario = Load(Valid());
  ASSERT_FALSE(scenario.ok());
  EXPECT_EQ(scenario.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(scenario.status().message(), HasSubstr("ws.yaml"));
  EXPECT_THAT(scenario.status().message(), HasSubstr("objects[0] 'wall'"));
}

TEST_F(ScenarioTest, MissingScenarioFileIsNotFound) {
  absl::StatusOr<Scenario> scenario = LoadScenarioFile((dir_ / "nope.yaml").string());
  ASSERT_FALSE(scenario.ok());
  EXPECT_EQ(scenario.status().code(), absl::StatusCode::kNotFound);
}

TEST(HorizontalTest, MeasuresTheToolAxisAgainstWorldUp) {
  Scenario::Horizontal horizontal;
  horizontal.enabled = true;
  horizontal.tool_axis_E = Eigen::Vector3d::UnitZ();
  horizontal.tolerance_rad = 10 * M_PI / 180;
  const Eigen::Matrix3d level = Eigen::Matrix3d::Identity();
  EXPECT_NEAR(HorizontalDeviation(horizontal, level), 0, 1e-12);
  EXPECT_TRUE(SatisfiesHorizontal(horizontal, level));
  // Tilting about x by 9 degrees is within 10; by 11 it is not.
  const Eigen::Matrix3d tilt9 =
      Eigen::AngleAxisd(9 * M_PI / 180, Eigen::Vector3d::UnitX()).matrix();
  const Eigen::Matrix3d tilt11 =
      Eigen::AngleAxisd(11 * M_PI / 180, Eigen::Vector3d::UnitY()).matrix();
  EXPECT_NEAR(HorizontalDeviation(horizontal, tilt9), 9 * M_PI / 180, 1e-12);
  EXPECT_TRUE(SatisfiesHorizontal(horizontal, tilt9));
  EXPECT_FALSE(SatisfiesHorizontal(horizontal, tilt11));
  // Turning about the vertical does not matter.
  const Eigen::Matrix3d yaw = Eigen::AngleAxisd(2.5, Eigen::Vector3d::UnitZ()).matrix();
  EXPECT_NEAR(HorizontalDeviation(horizontal, yaw * tilt9), 9 * M_PI / 180, 1e-12);
  // Upside down is pi away.
  const Eigen::Matrix3d flipped = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).matrix();
  EXPECT_NEAR(HorizontalDeviation(horizontal, flipped), M_PI, 1e-9);
  EXPECT_FALSE(SatisfiesHorizontal(horizontal, flipped));
  horizontal.enabled = false;
  EXPECT_TRUE(SatisfiesHorizontal(horizontal, flipped));
}

}  // namespace
}  // namespace vrc::scene
