#include "internal/model/srdf.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

#include "internal/testing/test_robots.h"

namespace vrc::model {
namespace {

using ::testing::AllOf;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::Pair;

constexpr char kSrdf[] = R"(<?xml version="1.0"?>
<robot name="arm">
  <group name="arm">
    <chain base_link="base" tip_link="tool"/>
  </group>
  <group name="hand">
    <link name="palm"/>
    <joint name="finger"/>
    <passive_joint name="ignored_inside_a_group"/>
  </group>
  <group name="both">
    <group name="arm"/>
    <group name="hand"/>
  </group>
  <group_state name="home" group="arm">
    <joint name="j1" value="0.5"/>
    <joint name="j2" value=" -1e-1 "/>
  </group_state>
  <virtual_joint name="v" type="fixed" parent_frame="world" child_link="base"/>
  <end_effector name="ee" group="hand" parent_link="tool"/>
  <disable_collisions link1="base" link2="l1" reason="Adjacent"/>
  <disable_collisions link1="l1" link2="l2"/>
  <passive_joint name="p"/>
</robot>
)";

TEST(SrdfTest, ReadsGroupsStatesPairsAndPassiveJoints) {
  const absl::StatusOr<Srdf> srdf = ParseSrdfString(kSrdf, "arm.srdf");
  ASSERT_TRUE(srdf.ok()) << srdf.status();
  EXPECT_EQ(srdf->robot_name, "arm");
  EXPECT_EQ(srdf->origin, "arm.srdf");
  ASSERT_EQ(srdf->groups.size(), 3u);
  EXPECT_EQ(srdf->GroupNames(), "arm, hand, both");
  const SrdfGroup* arm = srdf->FindGroup("arm");
  ASSERT_NE(arm, nullptr);
  ASSERT_EQ(arm->chains.size(), 1u);
  EXPECT_EQ(arm->chains[0].base_link, "base");
  EXPECT_EQ(arm->chains[0].tip_link, "tool");
  const SrdfGroup* hand = srdf->FindGroup("hand");
  ASSERT_NE(hand, nullptr);
  EXPECT_THAT(hand->links, ElementsAre("palm"));
  EXPECT_THAT(hand->joints, ElementsAre("finger"));
  EXPECT_THAT(srdf->FindGroup("both")->subgroups, ElementsAre("arm", "hand"));
  EXPECT_EQ(srdf->FindGroup("nope"), nullptr);
  ASSERT_EQ(srdf->group_states.size(), 1u);
  EXPECT_EQ(srdf->group_states[0].name, "home");
  EXPECT_EQ(srdf->group_states[0].group, "arm");
  EXPECT_THAT(srdf->group_states[0].values, ElementsAre(Pair("j1", 0.5), Pair("j2", -0.1)));
  ASSERT_EQ(srdf->disabled_collisions.size(), 2u);
  EXPECT_EQ(srdf->disabled_collisions[0].link1, "base");
  EXPECT_EQ(srdf->disabled_collisions[0].link2, "l1");
  EXPECT_EQ(srdf->disabled_collisions[0].reason, "Adjacent");
  EXPECT_EQ(srdf->disabled_collisions[1].reason, "");
  // Top-level passive joints only, as srdfdom reads them.
  EXPECT_THAT(srdf->passive_joints, ElementsAre("p"));
}

TEST(SrdfTest, ReadsThePandaFile) {
  const std::string path = testing::PandaSrdfPath();
  absl::StatusOr<Srdf> srdf = ParseSrdfFile(path);
  if (absl::IsNotFound(srdf.status())) GTEST_SKIP() << "no Panda SRDF at " << path;
  ASSERT_TRUE(srdf.ok()) << srdf.status();
  EXPECT_EQ(srdf->GroupNames(), "panda_arm, hand, panda_arm_hand");
  EXPECT_EQ(srdf->disabled_collisions.size(), 34u);
  EXPECT_EQ(srdf->group_states.size(), 5u);
  EXPECT_EQ(srdf->group_states[0].name, "ready");
  EXPECT_EQ(srdf->group_states[0].values.size(), 7u);
  EXPECT_DOUBLE_EQ(srdf->group_states[0].values[3].second, -2.356);
}

struct BadCase {
  std::string xml;
  std::vector<std::string> message_parts;
};

class SrdfBadFileTest : public ::testing::TestWithParam<BadCase> {};

TEST_P(SrdfBadFileTest, IsRefusedNamingTheFileElementAndValue) {
  const absl::StatusOr<Srdf> srdf = ParseSrdfString(GetParam().xml, "bad.srdf");
  ASSERT_FALSE(srdf.ok());
  EXPECT_EQ(srdf.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(srdf.status().message(), HasSubstr("bad.srdf: "));
  for (const std::string& part : GetParam().message_parts) {
    EXPECT_THAT(srdf.status().message(), HasSubstr(part));
  }
}

INSTANTIATE_TEST_SUITE_P(
    Cases, SrdfBadFileTest,
    ::testing::Values(
        BadCase{"<robot><group name='a'>", {"malformed XML at line"}},
        BadCase{"<urdf/>", {"root element is <urdf>"}},
        BadCase{"<robot><group/></robot>", {"<group> (line 1) has no 'name' attribute"}},
        BadCase{"<robot><group name='a'><chain base_link='b'/></group></robot>",
                {"<group name='a'>", "<chain>", "'tip_link'"}},
        BadCase{"<robot><group name='a'><joint/></group></robot>", {"<joint>", "'name'"}},
        BadCase{"<robot><group name='a'/><group_state name='s' group='a'>"
                "<joint name='j' value='up'/></group_state></robot>",
                {"<group_state name='s' group='a'>", "<joint name='j'>", "value 'up'"}},
        BadCase{"<robot><group name='a'/><group_state name='s' group='a'>"
                "<joint name='j' value='1 2'/></group_state></robot>",
                {"value '1 2'", "multi-DOF"}},
        BadCase{"<robot><group name='a'/><group_state name='s' group='a'>"
                "<joint name='j' value='nan'/></group_state></robot>",
                {"value 'nan'"}},
        BadCase{"<robot><group name='a'/><group_state name='s' group='a'>"
                "<joint name='j'/></group_state></robot>",
                {"<joint name='j'>", "'value'"}},
        BadCase{"<robot><group_state name='s'/></robot>", {"<group_state name='s'>", "'group'"}},
        BadCase{"<robot><group name='a'/><group_state name='s' group='b'/></robot>",
                {"group_state 's' is of group 'b'", "groups: a"}},
        BadCase{"<robot><group name='a'/><group name='a'/></robot>", {"two groups are named 'a'"}},
        BadCase{"<robot><group name='a'><group name='c'/></group></robot>",
                {"group 'a' includes group 'c'"}},
        BadCase{"<robot><group name='a'><group name='b'/></group>"
                "<group name='b'><group name='a'/></group></robot>",
                {"includes itself"}},
        BadCase{"<robot><disable_collisions link1='x'/></robot>",
                {"<disable_collisions link1='x'>", "'link2'"}}));

TEST(SrdfTest, MissingFileIsNotFound) {
  const absl::StatusOr<Srdf> srdf = ParseSrdfFile("/nonexistent/robot.srdf");
  EXPECT_EQ(srdf.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(srdf.status().message(), AllOf(HasSubstr("SRDF"), HasSubstr("/nonexistent")));
}

// TinyXML steps over a UTF-8 lead byte's whole sequence even when the text ends inside it, past
// the string's end (found by tests/fuzz: corpus/srdf/overflow-utf8-lead-at-end.srdf). The parser
// gives TinyXML the text up to its first NUL and NULs after it, so nothing past the text is
// read: here the bytes after the NUL would otherwise close the attribute and the element.
TEST(SrdfTest, AUtf8LeadByteAtTheEndReadsNothingPastTheText) {
  const std::string xml = std::string("<robot name=\"a\xcc") + '\0' + "b\"/>";
  const absl::StatusOr<Srdf> srdf = ParseSrdfString(xml, "cut.srdf");
  EXPECT_EQ(srdf.status().code(), absl::StatusCode::kInvalidArgument) << srdf->robot_name;
  EXPECT_THAT(srdf.status().message(), HasSubstr("cut.srdf"));
}

}  // namespace
}  // namespace vrc::model
