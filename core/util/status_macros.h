#pragma once

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"

// Returns the status of `expr` from the enclosing function when it is not OK.
#define SCAPE_RETURN_IF_ERROR(expr)                \
  do {                                             \
    const absl::Status scape_status_ = (expr);     \
    if (!scape_status_.ok()) return scape_status_; \
  } while (false)

#define SCAPE_STATUS_CONCAT_INNER_(a, b) a##b
#define SCAPE_STATUS_CONCAT_(a, b) SCAPE_STATUS_CONCAT_INNER_(a, b)

// Evaluates `expr` (an absl::StatusOr<T>); returns its status when not OK, else moves the value
// into `lhs`, which may be a declaration (`auto mesh`).
#define SCAPE_ASSIGN_OR_RETURN(lhs, expr) \
  SCAPE_ASSIGN_OR_RETURN_IMPL_(SCAPE_STATUS_CONCAT_(scape_statusor_, __LINE__), lhs, expr)
#define SCAPE_ASSIGN_OR_RETURN_IMPL_(tmp, lhs, expr) \
  auto tmp = (expr);                                 \
  if (!tmp.ok()) return std::move(tmp).status();     \
  lhs = std::move(tmp).value()

namespace scape {

// The same status with `prefix: ` in front of its message (OK stays OK): errors that name where
// they happened ("calib.txt:12: camera '3': ...").
inline absl::Status Prefixed(absl::string_view prefix, const absl::Status& status) {
  if (status.ok()) return status;
  return absl::Status(status.code(), absl::StrCat(prefix, ": ", status.message()));
}

}  // namespace scape
