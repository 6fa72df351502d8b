// Propagation helpers for absl::Status / absl::StatusOr, in the style used inside Abseil and
// Google code bases (Abseil does not export its own).
#pragma once

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define VRC_STATUS_CONCAT_INNER_(a, b) a##b
#define VRC_STATUS_CONCAT_(a, b) VRC_STATUS_CONCAT_INNER_(a, b)

// Returns from the enclosing function when `expr` (an absl::Status) is not OK.
#define VRC_RETURN_IF_ERROR(expr)              \
  do {                                         \
    const ::absl::Status vrc_status_ = (expr); \
    if (!vrc_status_.ok()) return vrc_status_; \
  } while (0)

// `lhs = value of expr`, or returns the error of the absl::StatusOr `expr`.
#define VRC_ASSIGN_OR_RETURN(lhs, expr) \
  VRC_ASSIGN_OR_RETURN_IMPL_(VRC_STATUS_CONCAT_(vrc_statusor_, __LINE__), lhs, expr)
#define VRC_ASSIGN_OR_RETURN_IMPL_(tmp, lhs, expr) \
  auto tmp = (expr);                               \
  if (!tmp.ok()) return std::move(tmp).status();   \
  lhs = std::move(tmp).value()
