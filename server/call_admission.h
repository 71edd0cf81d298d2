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

// One of the daemon's fit slots (DaemonState::slots), sets `*taken` when it was free;
// RESOURCE_EXHAUSTED naming max_concurrent_fits when every slot is busy. The caller releases it.
grpc::Status TakeFitSlot(DaemonState* state, bool* taken);

}  // namespace scape::server
