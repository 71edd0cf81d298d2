#pragma once

// The service's session calls: CreateSession, CloseSession and Render. Each handler admits the
// call, checks the request and finishes the call (at once, or from the preparation executor for
// the work that may take a while); it returns the call's reactor.

#include <grpcpp/grpcpp.h>

#include "scape/v1/fitting_service.pb.h"
#include "server/daemon_state.h"

namespace scape::server {

// Parses the rig, options and starting body, holds a place among max_sessions and builds the
// session (its fitter) on the preparation executor; the response names the session and the
// options in force.
grpc::ServerUnaryReactor* HandleCreateSession(DaemonState* state,
                                              grpc::CallbackServerContext* context,
                                              const v1::CreateSessionRequest* request,
                                              v1::Session* response);

// Removes a session (FAILED_PRECONDITION while a stream is attached); the response counts its
// frames fitted.
grpc::ServerUnaryReactor* HandleCloseSession(DaemonState* state,
                                             grpc::CallbackServerContext* context,
                                             const v1::CloseSessionRequest* request,
                                             v1::CloseSessionResponse* response);

// Draws a body's silhouettes in every camera of a session's rig, at full resolution, on the
// preparation executor.
grpc::ServerUnaryReactor* HandleRender(DaemonState* state, grpc::CallbackServerContext* context,
                                       const v1::RenderRequest* request,
                                       v1::RenderResponse* response);

}  // namespace scape::server
