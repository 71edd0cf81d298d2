#pragma once

// The one conversion of core statuses into gRPC ones.

#include <string>

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"

namespace scape::server {

// `s` as a gRPC status: the same code (absl and gRPC number their codes alike) and message.
inline grpc::Status ToGrpcStatus(const absl::Status& s) {
  return grpc::Status(static_cast<grpc::StatusCode>(s.code()), std::string(s.message()));
}

}  // namespace scape::server
