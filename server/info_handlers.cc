#include "server/info_handlers.h"

#include <mutex>

#include "proto/service_convert.h"
#include "server/call_admission.h"
#include "server/call_log.h"

#ifndef SCAPE_VERSION
#define SCAPE_VERSION "dev"
#endif

namespace scape::server {

using grpc::Status;
using grpc::StatusCode;

grpc::ServerUnaryReactor* HandleGetModelInfo(DaemonState* state,
                                             grpc::CallbackServerContext* context,
                                             const v1::GetModelInfoRequest* request,
                                             v1::ModelInfo* response) {
  CallLog log(state, "GetModelInfo", context);
  if (Status s = Admit(state, context, false); !s.ok()) return Reply(context, log, s);
  ModelInfoToProto(*state->engine.model, request->include_template(), response);
  response->set_model_path(state->engine.model_path);
  response->set_renderer(state->engine.renderer_name);
  response->set_server_version(SCAPE_VERSION);
  const ServerConfig& c = state->config;
  v1::Limits* l = response->mutable_limits();
  l->set_max_cameras(c.max_cameras);
  l->set_max_image_side(c.max_image_side);
  l->set_max_image_bytes(c.max_image_bytes);
  l->set_max_message_bytes(c.max_message_bytes);
  l->set_max_frames_per_request(c.max_frames_per_request);
  l->set_max_fit_threads(c.MaxFitThreads());
  l->set_max_sessions(c.max_sessions);
  l->set_max_concurrent_fits(c.max_concurrent_fits);
  l->set_stream_queue_frames(c.stream_queue_frames);
  l->set_idle_session_timeout_s(c.idle_session_timeout_s);
  l->set_max_shape_frames(Session::kMaxShapeFrames);
  return Reply(context, log, Status::OK);
}

grpc::ServerUnaryReactor* HandleGetMetrics(DaemonState* state, grpc::CallbackServerContext* context,
                                           const v1::GetMetricsRequest* request,
                                           v1::Metrics* response) {
  CallLog log(state, "GetMetrics", context);
  if (Status s = Admit(state, context, false); !s.ok()) return Reply(context, log, s);
  state->metrics.ToProto(response);
  state->FillGauges(response);
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  reactor->Finish(Status::OK);  // not logged per call: scrapers poll it
  state->metrics.RecordRequest("GetMetrics", 0, 0);
  return reactor;
}

}  // namespace scape::server
