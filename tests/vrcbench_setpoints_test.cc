// `vrcbench setpoints` end to end: it starts the real machinebox (virtual bus), streams to it and
// prints one JSON object whose figures come from the box's /metrics. Counts and keys only, no
// timing thresholds (the machine is shared).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "internal/testing/service_process.h"

namespace vrc {
namespace {

using ::testing::HasSubstr;

std::string Vrcbench() { return std::string(VRC_BINARY_DIR) + "/bin/vrcbench"; }

TEST(VrcbenchSetpoints, OneShortRunPrintsTheBoxFiguresAsJson) {
  const testing::ExecResult r =
      // A 100 ms lead (4 cycles): a shared, loaded machine must not stall the stream.
      testing::Exec(Vrcbench() + " setpoints --seconds 1 --cycles-ms 25 --lead-ms 100 --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(r.out, nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(j.is_discarded()) << r.out;
  EXPECT_EQ(j["experiment"], "setpoints");
  EXPECT_DOUBLE_EQ(j["paper_latency_s"].get<double>(), 0.004);
  ASSERT_EQ(j["rows"].size(), 1u);
  const nlohmann::json& row = j["rows"][0];
  EXPECT_EQ(row["cycle_ms"], 25);
  EXPECT_EQ(row["lead"], 4);
  EXPECT_EQ(row["stream_status"], "OK");
  EXPECT_EQ(row["setpoints"], 41);  // 1 s at 25 ms, both ends
  EXPECT_EQ(row["sent"], 41);
  const int played = row["played"].get<int>();
  EXPECT_GT(played, 0);
  EXPECT_EQ(played + row["late"].get<int>(), 41);
  // The box observed each played setpoint once in each latency histogram.
  for (const char* key : {"transport", "queueing"}) {
    SCOPED_TRACE(key);
    ASSERT_TRUE(row[key].is_object()) << row.dump();
    EXPECT_EQ(row[key]["count"].get<double>(), played);
    for (const char* figure : {"mean_s", "p50_s", "p99_s", "max_le_s"}) {
      EXPECT_TRUE(row[key].contains(figure)) << figure;
    }
    EXPECT_LE(row[key]["p50_s"].get<double>(), row[key]["p99_s"].get<double>());
  }
  // Every cycle the box ran in the window observed its jitter once, and its period once (but the
  // box's very first cycle, which has no period, if it fell in the window): at least one cycle
  // per played setpoint.
  ASSERT_TRUE(row["jitter"].is_object()) << row.dump();
  const double cycles = row["jitter"]["count"].get<double>();
  EXPECT_GE(cycles, played);
  const double periods = row["period"]["count"].get<double>();
  EXPECT_GE(periods, cycles - 1);
  EXPECT_LE(periods, cycles);
  for (const char* figure : {"mean_s", "p50_s", "p99_s", "max_le_s"}) {
    SCOPED_TRACE(figure);
    ASSERT_TRUE(row["jitter"][figure].is_number()) << row["jitter"].dump();
    EXPECT_GE(row["jitter"][figure].get<double>(), 0);  // a wake-up is never before its slot
  }
  EXPECT_LE(row["jitter"]["p50_s"].get<double>(), row["jitter"]["p99_s"].get<double>());
  // Missed cycles: slots the box skipped during the stream, a whole count, fewer than the
  // stream's 41 slots (the stream completed, so the box kept its schedule for most of them).
  const double missed = row["missed_cycles"].get<double>();
  EXPECT_EQ(missed, std::floor(missed));
  EXPECT_GE(missed, 0);
  EXPECT_LT(missed, 41);
  EXPECT_EQ(row["send_to_feedback"]["count"].get<int>(), played);
  EXPECT_TRUE(row["flood"].is_null()) << "no --flood";
}

// --flood: while the stream plays, other clients send large ExecuteTrajectory requests that the
// box refuses, and bursts of idle connections; the row reports the box's missed cycles and cycle
// gaps beside the flood's counts. Counts and keys only (the stream itself may stall on a loaded
// machine: its client is not real-time; the exit code then says so).
TEST(VrcbenchSetpoints, AFloodedRunReportsMissedCyclesAndCycleGaps) {
  const testing::ExecResult r = testing::Exec(
      Vrcbench() +
      " setpoints --seconds 3 --cycles-ms 25 --lead-ms 250 --flood 2 --flood-connections 50 "
      "--json");
  ASSERT_TRUE(r.exit_code == 0 || r.exit_code == 1) << r.out;
  const nlohmann::json j = nlohmann::json::parse(r.out, nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(j.is_discarded()) << r.out;
  EXPECT_EQ(j["flood"], 2);
  ASSERT_EQ(j["rows"].size(), 1u);
  const nlohmann::json& row = j["rows"][0];
  EXPECT_EQ(r.exit_code == 0, row["stream_status"] == "OK") << row["stream_status"];
  ASSERT_TRUE(row["missed_cycles"].is_number()) << row.dump();
  const double missed = row["missed_cycles"].get<double>();
  EXPECT_EQ(missed, std::floor(missed));
  EXPECT_GE(missed, 0);
  ASSERT_TRUE(row["cycle_gap"].is_object()) << row.dump();
  for (const char* figure : {"p50_s", "p99_s", "max_s"}) {
    SCOPED_TRACE(figure);
    ASSERT_TRUE(row["cycle_gap"][figure].is_number()) << row["cycle_gap"].dump();
    EXPECT_GT(row["cycle_gap"][figure].get<double>(), 0);
  }
  EXPECT_LE(row["cycle_gap"]["p50_s"].get<double>(), row["cycle_gap"]["p99_s"].get<double>());
  for (const char* figure : {"p50_s", "p99_s", "max_s"}) {
    EXPECT_TRUE(row["feedback_gap"][figure].is_number()) << row["feedback_gap"].dump();
  }
  const nlohmann::json& flood = row["flood"];
  ASSERT_TRUE(flood.is_object()) << row.dump();
  EXPECT_EQ(flood["clients"], 2);
  EXPECT_GT(flood["request_bytes"].get<double>(), 6 << 20);
  EXPECT_GE(flood["requests"].get<int>(), 1);
  EXPECT_EQ(flood["refused"].get<int>() + flood["other_outcomes"].get<int>(),
            flood["requests"].get<int>());
  EXPECT_EQ(flood["connections_per_burst"], 50);
  EXPECT_GE(flood["connection_bursts"].get<int>(), 1);
  for (const char* figure : {"refusal_p50_s", "refusal_max_s", "connections_opened"}) {
    EXPECT_TRUE(flood[figure].is_number()) << figure;
  }
}

TEST(VrcbenchSetpoints, RefusesABadCycleNamingIt) {
  const testing::ExecResult r =
      testing::Exec(Vrcbench() + " setpoints --cycles-ms 25,0 --json 2>&1");
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_THAT(r.out, HasSubstr("'0' is not a cycle of 1..50 ms"));
}

}  // namespace
}  // namespace vrc
