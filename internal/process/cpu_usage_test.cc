#include "internal/process/cpu_usage.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "internal/common/cpu_clock.h"

namespace vrc::process {
namespace {

// Spins on this thread until the process has used `seconds` more CPU time (not wall time: on a
// loaded machine 0.3 s of wall time gave the process only 0.1 s of CPU).
void Spin(double seconds) {
  const double end = vrc::ProcessCpuSeconds() + seconds;
  volatile double x = 0;
  while (vrc::ProcessCpuSeconds() < end) {
    for (int i = 0; i < 1000; ++i) x = std::sqrt(x + 1.0);
  }
}

TEST(ProcessCpuSecondsTest, OwnProcessAgreesWithTheCpuClock) {
  Spin(0.3);
  absl::StatusOr<double> from_proc = ProcessCpuSeconds(getpid());
  const double from_clock = vrc::ProcessCpuSeconds();
  ASSERT_TRUE(from_proc.ok()) << from_proc.status();
  // /proc counts in clock ticks (1/100 s here): a few ticks apart at most.
  EXPECT_GT(*from_proc, 0.1);
  EXPECT_NEAR(*from_proc, from_clock, 0.1);
}

TEST(ProcessCpuSecondsTest, GrowsWithWork) {
  absl::StatusOr<double> before = ProcessCpuSeconds(getpid());
  Spin(0.3);
  absl::StatusOr<double> after = ProcessCpuSeconds(getpid());
  ASSERT_TRUE(before.ok() && after.ok());
  EXPECT_GT(*after - *before, 0.1);
}

TEST(ProcessCpuSecondsTest, AMissingProcessIsNotFound) {
  absl::StatusOr<double> gone = ProcessCpuSeconds(0x7ffffff0);
  EXPECT_EQ(gone.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(gone.status().message(), ::testing::HasSubstr("2147483632"));
}

TEST(ReadMachineCpuTest, BusyGrowsWhileThisProcessSpins) {
  absl::StatusOr<MachineCpu> before = ReadMachineCpu();
  Spin(0.3);
  absl::StatusOr<MachineCpu> after = ReadMachineCpu();
  ASSERT_TRUE(before.ok() && after.ok());
  EXPECT_GT(before->total_s, 0);
  EXPECT_LE(before->busy_s, before->total_s);
  // At least this thread's share: one core for 0.3 s (a tick or two of slack).
  EXPECT_GT(after->busy_s - before->busy_s, 0.25);
  EXPECT_GE(after->total_s - after->busy_s, before->total_s - before->busy_s);
}

}  // namespace
}  // namespace vrc::process
