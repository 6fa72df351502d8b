#include "internal/cli/flags.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace vrc::cli {
namespace {

using ::testing::HasSubstr;

TEST(FlagSetTest, ParsesEverySpelling) {
  FlagSet flags("test");
  std::string name;
  bool json = false;
  int kmax = 0;
  uint64_t seed = 0;
  double step = 0;
  std::vector<std::string> paths;
  flags.Add("name", &name, "");
  flags.Add("json", &json, "");
  flags.Add("kmax", &kmax, "");
  flags.Add("seed", &seed, "");
  flags.Add("step", &step, "");
  flags.Add("package-path", &paths, "");
  ASSERT_TRUE(flags
                  .Parse({"--name=pick", "--json", "--kmax", "12", "--seed=7", "pos", "--step",
                          "0.5", "--package-path", "a", "--package-path=b"})
                  .ok());
  EXPECT_EQ(name, "pick");
  EXPECT_TRUE(json);
  EXPECT_EQ(kmax, 12);
  EXPECT_EQ(seed, 7u);
  EXPECT_EQ(step, 0.5);
  EXPECT_THAT(paths, ::testing::ElementsAre("a", "b"));
  EXPECT_THAT(flags.positional(), ::testing::ElementsAre("pos"));
  EXPECT_TRUE(flags.WasSet("kmax"));
  EXPECT_FALSE(flags.help_requested());
}

TEST(FlagSetTest, ErrorsNameTheFlag) {
  FlagSet flags("test");
  int kmax = 0;
  double step = 0;
  flags.Add("kmax", &kmax, "");
  flags.Add("step", &step, "");
  absl::Status unknown = flags.Parse({"--nope"});
  EXPECT_EQ(unknown.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(unknown.message(), HasSubstr("--nope"));
  EXPECT_THAT(flags.Parse({"--kmax=abc"}).message(), HasSubstr("--kmax: 'abc' is not an integer"));
  EXPECT_THAT(flags.Parse({"--step=nan"}).message(), HasSubstr("finite"));
  EXPECT_THAT(flags.Parse({"--kmax"}).message(), HasSubstr("needs a value"));
}

TEST(FlagSetTest, PositionalArgumentsAreNamedWhenNoneAreExpected) {
  FlagSet flags("test");
  int kmax = 0;
  flags.Add("kmax", &kmax, "");
  ASSERT_TRUE(flags.Parse({"--kmax=3"}).ok());
  EXPECT_TRUE(flags.ExpectNoPositional().ok());
  ASSERT_TRUE(flags.Parse({"--kmax=3", "extra", "more"}).ok());
  const absl::Status s = flags.ExpectNoPositional();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "unexpected argument 'extra'");
}

TEST(FlagSetTest, HelpListsEveryFlag) {
  FlagSet flags("prog [flags]");
  int kmax = 150000;
  flags.Add("kmax", &kmax, "iteration limit");
  ASSERT_TRUE(flags.Parse({"--help"}).ok());
  EXPECT_TRUE(flags.help_requested());
  EXPECT_THAT(flags.Help(), HasSubstr("--kmax"));
  EXPECT_THAT(flags.Help(), HasSubstr("150000"));
}

TEST(NumberListTest, RejectsNanAndGarbage) {
  auto ok = ParseNumberList("0.1, -2,3e-1", "--goal-joints");
  ASSERT_TRUE(ok.ok());
  EXPECT_THAT(*ok, ::testing::ElementsAre(0.1, -2, 0.3));
  auto nan = ParseNumberList("0.1,nan", "--goal-joints");
  EXPECT_EQ(nan.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(nan.status().message(), HasSubstr("--goal-joints: 'nan'"));
  EXPECT_FALSE(ParseNumberList("", "--x").ok());
  EXPECT_FALSE(ParseNumberList("1,,2", "--x").ok());
}

}  // namespace
}  // namespace vrc::cli
