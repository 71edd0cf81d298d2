#pragma once

// Admission of a call by the fitting service: the caller's token and, for calls that start work,
// the daemon's shutdown.

#include <grpcpp/grpcpp.h>

#include "server/daemon_state.h"

namespace scape::server {

// UNAVAILABLE: the daemon is shutting down, the call should go to another server.
grpc::Status ShuttingDown();

// The token check (DaemonState::CheckAuth) and, when `starts_work`, ShuttingDown() once the
// daemon drains; OK when the call may go on.
grpc::Status Admit(const DaemonState* state, const grpc::CallbackServerContext* context,
                   bool starts_work);

}  // namespace scape::server
