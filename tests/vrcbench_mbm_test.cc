// `vrcbench mbm` end to end on the shared MotionBenchMaker problems (skips without them): two box
// problems with CONNECT and OMPL RRT-Connect, the JSON rows, and OMPL's log format. Counts and
// keys only, no timing thresholds (the machine is shared).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/strings/str_split.h"
#include "internal/testing/service_process.h"
#include "internal/testing/test_robots.h"

namespace vrc {
namespace {

using ::testing::HasSubstr;

TEST(VrcbenchMbm, TwoBoxProblemsGiveTheRowsAndAnOmplLog) {
  if (!testing::HavePanda()) GTEST_SKIP() << "no Panda at " << testing::PandaUrdfPath();
  const std::string problems = testing::MotionBenchMakerPandaDir();
  if (!std::filesystem::is_directory(problems + "/box")) {
    GTEST_SKIP() << "no MotionBenchMaker problems at " << problems;
  }
  const std::string log = ::testing::TempDir() + "/vrcbench_mbm_test.log";
  const testing::ExecResult r = testing::Exec(
      testing::Bin("vrcbench") + " mbm --robot " + testing::PandaUrdfPath() + " --srdf " +
      testing::PandaSrdfPath() + " --group panda_arm --package-path " + testing::PandaRobotsDir() +
      " --problems " + problems +
      " --families box --problems-per-family 2 --planners connect,ompl-rrtconnect --json"
      " --ompl-log " +
      log);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(r.out, nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(j.is_discarded()) << r.out;
  EXPECT_EQ(j["experiment"], "mbm");
  ASSERT_EQ(j["rows"].size(), 2u) << j.dump();  // one family: no "all" rows
  for (const nlohmann::json& row : j["rows"]) {
    SCOPED_TRACE(row.dump());
    EXPECT_EQ(row["family"], "box");
    EXPECT_EQ(row["problems"], 2);
    for (const char* key : {"time_s", "path_length", "duration_s", "cd_queries"}) {
      ASSERT_TRUE(row[key].is_object()) << key;
      EXPECT_TRUE(row[key]["median"].is_number()) << key;
    }
    EXPECT_TRUE(row["time_s"]["mean"].is_number());
    EXPECT_TRUE(row["time_s"]["p95"].is_number());
    EXPECT_LE(row["time_s"]["median"].get<double>(), row["time_s"]["p95"].get<double>());
  }
  const nlohmann::json& connect = j["rows"][0];
  EXPECT_EQ(connect["planner"], "connect");
  EXPECT_EQ(connect["solved"], 2);
  EXPECT_GT(connect["path_length"]["median"].get<double>(), 0);
  EXPECT_GT(connect["duration_s"]["median"].get<double>(), 0);
  EXPECT_GT(connect["cd_queries"]["median"].get<double>(), 0);
  EXPECT_EQ(j["rows"][1]["planner"], "ompl-rrtconnect");
  EXPECT_TRUE(j["unsolved"].is_array());

  // OMPL's log: its header lines, one block per planner with 2 runs of 12 properties.
  const std::string text = testing::ReadFile(log);
  EXPECT_THAT(text, HasSubstr("\nExperiment MotionBenchMaker_box\n"));
  EXPECT_THAT(text, HasSubstr("\n10 seconds per run\n"));
  EXPECT_THAT(text, HasSubstr("\n2 runs per planner\n"));
  EXPECT_THAT(text, HasSubstr("\n2 planners\nvrc_CONNECT\n0 common properties\n"));
  EXPECT_THAT(text, HasSubstr("\ngeometric_RRTConnect\n"));
  EXPECT_THAT(text, HasSubstr("\ntime REAL\n"));
  EXPECT_THAT(text, HasSubstr("\nsolved BOOLEAN\n"));
  const std::vector<std::string> lines = absl::StrSplit(text, '\n');
  int run_lines = 0;
  for (const std::string& line : lines) {
    if (line.size() > 2 && line.substr(line.size() - 2) == "; ") {
      ++run_lines;
      EXPECT_EQ(std::count(line.begin(), line.end(), ';'), 12) << line;
    }
  }
  EXPECT_EQ(run_lines, 4);
}

}  // namespace
}  // namespace vrc
