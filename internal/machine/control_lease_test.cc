#include "internal/machine/control_lease.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace vrc::machine {
namespace {

using ::testing::HasSubstr;

const MonoTime kT0 = MonoTime{} + std::chrono::hours(1);

TEST(ControlLeaseTest, OneClientAtATime) {
  ControlLease lease;
  absl::StatusOr<LeaseToken> a = lease.Acquire("hmi-1", kT0);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->client, "hmi-1");
  EXPECT_NE(a->id, 0u);
  EXPECT_TRUE(lease.Check(*a, kT0).ok());
  EXPECT_EQ(lease.holder(kT0), "hmi-1");

  absl::StatusOr<LeaseToken> b = lease.Acquire("planner", kT0);
  EXPECT_EQ(b.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(b.status().message(), HasSubstr("machine box is controlled by 'hmi-1'"));
  // The holder itself, under the same name, does not get a second token either.
  EXPECT_EQ(lease.Acquire("hmi-1", kT0).status().code(), absl::StatusCode::kFailedPrecondition);

  const LeaseToken forged{a->id + 1, "planner"};
  absl::Status s = lease.Check(forged, kT0);
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("machine box is controlled by 'hmi-1'"));
  s = lease.Release(forged, kT0);
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);

  EXPECT_TRUE(lease.CheckHolder("hmi-1", kT0).ok());
  EXPECT_EQ(lease.CheckHolder("planner", kT0).message(), "machine box is controlled by 'hmi-1'");
  EXPECT_EQ(lease.CheckHolder("", kT0).message(), "machine box is controlled by 'hmi-1'");

  ASSERT_TRUE(lease.Release(*a, kT0).ok());
  EXPECT_TRUE(lease.CheckHolder("planner", kT0).ok());
  EXPECT_EQ(lease.holder(kT0), std::nullopt);
  s = lease.Check(*a, kT0);
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("no client controls the machine box; acquire control first"));

  b = lease.Acquire("planner", kT0);
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_NE(b->id, a->id);
  // The old token does not come back to life.
  EXPECT_THAT(lease.Check(*a, kT0).message(), HasSubstr("controlled by 'planner'"));
}

TEST(ControlLeaseTest, EmptyNameIsRefused) {
  ControlLease lease;
  absl::StatusOr<LeaseToken> a = lease.Acquire("", kT0);
  EXPECT_EQ(a.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(a.status().message(), HasSubstr("client name is empty"));
}

TEST(ControlLeaseTest, ExpiresWhenUnusedAndRenewsOnUse) {
  ControlLease lease(absl::Seconds(30));
  absl::StatusOr<LeaseToken> a = lease.Acquire("hmi-1", kT0);
  ASSERT_TRUE(a.ok());
  // Used at 20 s: renewed until 50 s.
  EXPECT_TRUE(lease.Check(*a, kT0 + std::chrono::seconds(20)).ok());
  EXPECT_EQ(lease.Acquire("planner", kT0 + std::chrono::seconds(45)).status().code(),
            absl::StatusCode::kFailedPrecondition);
  // Unused from 20 s to 51 s: expired, another client may take over.
  EXPECT_EQ(lease.holder(kT0 + std::chrono::seconds(51)), std::nullopt);
  absl::StatusOr<LeaseToken> b = lease.Acquire("planner", kT0 + std::chrono::seconds(51));
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_THAT(lease.Check(*a, kT0 + std::chrono::seconds(52)).message(),
              HasSubstr("machine box is controlled by 'planner'"));
}

TEST(ControlLeaseTest, OwnExpiredLeaseSaysSo) {
  ControlLease lease(absl::Seconds(30));
  absl::StatusOr<LeaseToken> a = lease.Acquire("hmi-1", kT0);
  ASSERT_TRUE(a.ok());
  const absl::Status s = lease.Check(*a, kT0 + std::chrono::seconds(31));
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("control lease of 'hmi-1' expired after 30s"));
  EXPECT_TRUE(lease.Acquire("hmi-1", kT0 + std::chrono::seconds(31)).ok());
}

}  // namespace
}  // namespace vrc::machine
