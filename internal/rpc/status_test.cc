#include "internal/rpc/status.h"

#include <gtest/gtest.h>

namespace vrc::rpc {
namespace {

TEST(StatusTest, OkIsOkBothWays) {
  EXPECT_TRUE(ToGrpcStatus(absl::OkStatus()).ok());
  EXPECT_TRUE(FromGrpcStatus(grpc::Status::OK, "collisiond x CheckAngles").ok());
}

TEST(StatusTest, EveryCodeKeepsItsNumberAndMessage) {
  for (int code = 1; code <= 16; ++code) {
    const absl::Status in(static_cast<absl::StatusCode>(code), "positions[2] is NaN");
    const grpc::Status out = ToGrpcStatus(in);
    EXPECT_EQ(static_cast<int>(out.error_code()), code);
    EXPECT_EQ(out.error_message(), "positions[2] is NaN");
    const absl::Status back = FromGrpcStatus(out);
    EXPECT_EQ(back, in) << code;
  }
  // The names agree, not only the numbers.
  EXPECT_EQ(ToGrpcStatus(absl::NotFoundError("scene abc not registered")).error_code(),
            grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(ToGrpcStatus(absl::FailedPreconditionError("model")).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(ToGrpcStatus(absl::DeadlineExceededError("late")).error_code(),
            grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_EQ(ToGrpcStatus(absl::UnavailableError("gone")).error_code(),
            grpc::StatusCode::UNAVAILABLE);
}

TEST(StatusTest, TransportErrorsArePrefixedWithWhatWasCalled) {
  const absl::Status s = FromGrpcStatus(
      grpc::Status(grpc::StatusCode::UNAVAILABLE, "failed to connect to all addresses"),
      "collisiond 127.0.0.1:50061 CheckBatch");
  EXPECT_EQ(s.code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(s.message(),
            "collisiond 127.0.0.1:50061 CheckBatch: failed to connect to all addresses");
  const absl::Status plain =
      FromGrpcStatus(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "Deadline Exceeded"));
  EXPECT_EQ(plain, absl::DeadlineExceededError("Deadline Exceeded"));
}

}  // namespace
}  // namespace vrc::rpc
