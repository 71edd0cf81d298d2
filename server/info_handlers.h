#pragma once

// The service's calls about the daemon itself: GetModelInfo and GetMetrics. Each handler admits the
// call, fills the response and finishes the call; it returns the call's reactor.

#include <grpcpp/grpcpp.h>

#include "scape/v1/fitting_service.pb.h"
#include "server/daemon_state.h"

namespace scape::server {

// The model (with its template mesh when asked), the renderer, the daemon's version and limits.
grpc::ServerUnaryReactor* HandleGetModelInfo(DaemonState* state,
                                             grpc::CallbackServerContext* context,
                                             const v1::GetModelInfoRequest* request,
                                             v1::ModelInfo* response);

// The counters and the gauges (sessions, streams, fits, executor and job queues). Counted in the
// metrics but not logged per call (scrapers poll it).
grpc::ServerUnaryReactor* HandleGetMetrics(DaemonState* state, grpc::CallbackServerContext* context,
                                           const v1::GetMetricsRequest* request,
                                           v1::Metrics* response);

}  // namespace scape::server
