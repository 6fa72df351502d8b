#include "internal/machine/module_map.h"

#include <gtest/gtest.h>

namespace vrc::machine {
namespace {

TEST(ParseModuleMapTest, EmptyIsIdsOneToNWithoutOffsetOrSignFlip) {
  absl::StatusOr<std::vector<ModuleMapEntry>> map = ParseModuleMap("", 3);
  ASSERT_TRUE(map.ok()) << map.status();
  ASSERT_EQ(map->size(), 3u);
  for (int j = 0; j < 3; ++j) {
    EXPECT_EQ((*map)[static_cast<size_t>(j)].id, j + 1);
    EXPECT_EQ((*map)[static_cast<size_t>(j)].offset, 0);
    EXPECT_EQ((*map)[static_cast<size_t>(j)].sign, 1);
  }
}

TEST(ParseModuleMapTest, ReadsEachEntryInJointOrder) {
  absl::StatusOr<std::vector<ModuleMapEntry>> map = ParseModuleMap("12:0.1:1,11:0.5:-1", 2);
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ((*map)[0].id, 12);
  EXPECT_EQ((*map)[0].offset, 0.1);
  EXPECT_EQ((*map)[1].id, 11);
  EXPECT_EQ((*map)[1].sign, -1);
}

TEST(ParseModuleMapTest, RefusalsNameTheEntry) {
  auto message = [](absl::string_view spec, int n) {
    absl::StatusOr<std::vector<ModuleMapEntry>> map = ParseModuleMap(spec, n);
    EXPECT_EQ(map.status().code(), absl::StatusCode::kInvalidArgument);
    return std::string(map.status().message());
  };
  EXPECT_EQ(message("1:0:1,2:x:1", 2), "--modules entry '2:x:1' is not ID:OFFSET:SIGN");
  EXPECT_EQ(message("1:0", 1), "--modules entry '1:0' is not ID:OFFSET:SIGN");
  EXPECT_EQ(message("40:0:1", 1), "--modules entry '40:0:1': id 40 outside 1..31");
  EXPECT_EQ(message("1:0:1,2:0:2", 2), "--modules entry '2:0:2': sign 2 must be 1 or -1");
  EXPECT_EQ(message("2:0:1,2:0:1", 2), "--modules: module id 2 is used twice");
  EXPECT_EQ(message("1:0:1,2:0:1", 3), "--modules has 2 entries but the robot has 3 joints");
}

TEST(ApplyModuleMapTest, WiresJointJToModuleIndexJ) {
  std::vector<JointConfig> joints(2);
  joints[0].module_index = 5;
  ApplyModuleMap({{12, 0.1, 1}, {11, 0.5, -1}}, &joints);
  EXPECT_EQ(joints[0].module_index, 0);
  EXPECT_EQ(joints[0].module_id, 12);
  EXPECT_EQ(joints[0].offset, 0.1);
  EXPECT_EQ(joints[1].module_index, 1);
  EXPECT_EQ(joints[1].module_id, 11);
  EXPECT_EQ(joints[1].sign, -1);
}

}  // namespace
}  // namespace vrc::machine
