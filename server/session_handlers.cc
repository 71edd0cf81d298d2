#include "server/session_handlers.h"

#include <chrono>
#include <memory>

#include <opencv2/core.hpp>

#include "absl/strings/str_cat.h"
#include "core/measure/shape_controls.h"
#include "core/util/status_macros.h"
#include "proto/service_convert.h"
#include "server/call_admission.h"
#include "server/call_log.h"
#include "server/fit_setup.h"
#include "server/grpc_status.h"
#include "server/request_validation.h"
#include "server/session.h"

namespace scape::server {

using grpc::Status;
using grpc::StatusCode;

grpc::ServerUnaryReactor* HandleCreateSession(DaemonState* state,
                                              grpc::CallbackServerContext* context,
                                              const v1::CreateSessionRequest* request,
                                              v1::Session* response) {
  auto log = std::make_shared<CallLog>(state, "CreateSession", context);
  if (Status s = Admit(state, context, true); !s.ok()) return Reply(context, *log, s);
  auto setup = ParseFitSetup(state, request->has_rig(), request->rig(), request->options(),
                             request->start());
  absl::Status st = setup.status();
  if (st.ok()) st = CheckLabel(request->label(), "label");
  if (st.ok() && request->has_resume()) st = ParseResume(state, request->resume(), &*setup);
  if (st.ok()) st = state->sessions.Reserve();
  if (!st.ok()) return Reply(context, *log, ToGrpcStatus(st));
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  auto shared = std::make_shared<FitSetup>(std::move(*setup));
  const bool posted =
      state->prep_executor->NewStrand()->Post([state, request, response, reactor, log, shared] {
        auto session = Session::Create(&state->engine, NewId("s-"), request->label(), shared->rig,
                                       shared->options, shared->fields,
                                       shared->start ? &*shared->start : nullptr,
                                       shared->progress ? &*shared->progress : nullptr);
        if (!session.ok()) {
          state->sessions.Unreserve();
          reactor->Finish(log->Done(ToGrpcStatus(session.status())));
          return;
        }
        std::shared_ptr<Session> s = std::move(*session);
        s->strand = state->fit_executor->NewStrand();
        state->sessions.Insert(s);
        response->set_session_id(s->id());
        *response->mutable_options() = s->options();
        response->set_idle_timeout_s(state->sessions.idle_timeout_s());
        response->set_label(s->label());
        for (const Camera& c : s->rig().cameras) response->add_cameras(c.name);
        reactor->Finish(log->Done(
            Status::OK, absl::StrCat("session=", s->id(), " cameras=", s->rig().NumCameras())));
      });
  if (!posted) {
    state->sessions.Unreserve();
    reactor->Finish(log->Done(ShuttingDown()));
  }
  return reactor;
}

grpc::ServerUnaryReactor* HandleCloseSession(DaemonState* state,
                                             grpc::CallbackServerContext* context,
                                             const v1::CloseSessionRequest* request,
                                             v1::CloseSessionResponse* response) {
  auto log = std::make_shared<CallLog>(state, "CloseSession", context);
  const int shape_frames = request->posture_invariant_shape_frames();
  if (Status s = Admit(state, context, shape_frames > 0); !s.ok()) return Reply(context, *log, s);
  if (absl::Status st = CheckId(request->session_id(), "session_id"); !st.ok())
    return Reply(context, *log, ToGrpcStatus(st));
  if (shape_frames < 0 || shape_frames > Session::kMaxShapeFrames)
    return Reply(context, *log,
                 Status(grpc::StatusCode::INVALID_ARGUMENT,
                        absl::StrCat("posture_invariant_shape_frames: ", shape_frames,
                                     " is outside [0, ", Session::kMaxShapeFrames, "]")));
  if (shape_frames == 0) {
    auto session = state->sessions.Close(request->session_id());
    if (!session.ok()) return Reply(context, *log, ToGrpcStatus(session.status()));
    response->set_frames_fitted((*session)->frames_fitted());
    return Reply(context, *log, Status::OK, absl::StrCat("session=", request->session_id()));
  }
  // The shape first, from the open session, which is closed only once the shape is made.
  auto open = state->sessions.Find(request->session_id());
  if (!open.ok()) return Reply(context, *log, ToGrpcStatus(open.status()));
  if ((*open)->frames_fitted() == 0)
    return Reply(context, *log,
                 Status(grpc::StatusCode::FAILED_PRECONDITION,
                        absl::StrCat("session ", request->session_id(),
                                     " has fitted no frame: no posture-invariant shape")));
  // A reconstruction per frame, as heavy as a fit: in a fit slot, on the fitting executor.
  bool slot = false;
  if (Status s = TakeFitSlot(state, &slot); !s.ok()) return Reply(context, *log, s);
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  std::shared_ptr<Session> s = *open;
  const bool posted =
      state->fit_executor->NewStrand()->Post([state, response, reactor, log, s, shape_frames] {
        const auto t0 = std::chrono::steady_clock::now();
        absl::StatusOr<SequenceShape> shape = s->PostureInvariantShape(shape_frames);
        const double seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        state->slots.Release();
        if (!shape.ok()) {
          reactor->Finish(log->Done(ToGrpcStatus(shape.status())));
          return;
        }
        auto closed = state->sessions.Close(s->id());
        if (!closed.ok()) {
          reactor->Finish(log->Done(ToGrpcStatus(closed.status())));
          return;
        }
        response->set_frames_fitted(s->frames_fitted());
        v1::SequenceShape* out = response->mutable_posture_invariant_shape();
        SequenceShapeToProto(*shape, out);
        out->set_seconds(seconds);
        reactor->Finish(log->Done(
            Status::OK, absl::StrCat("session=", s->id(), " shape_frames=", shape->frames)));
      });
  if (!posted) {
    state->slots.Release();
    reactor->Finish(log->Done(ShuttingDown()));
  }
  return reactor;
}

grpc::ServerUnaryReactor* HandleRender(DaemonState* state, grpc::CallbackServerContext* context,
                                       const v1::RenderRequest* request,
                                       v1::RenderResponse* response) {
  auto log = std::make_shared<CallLog>(state, "Render", context);
  if (Status s = Admit(state, context, true); !s.ok()) return Reply(context, *log, s);
  if (absl::Status st = CheckId(request->session_id(), "session_id"); !st.ok())
    return Reply(context, *log, ToGrpcStatus(st));
  auto session = state->sessions.Find(request->session_id());
  if (!session.ok()) return Reply(context, *log, ToGrpcStatus(session.status()));
  auto body = BodyParamsFromProto(request->body(), *state->engine.model, "body");
  if (!body.ok()) return Reply(context, *log, ToGrpcStatus(body.status()));
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  std::shared_ptr<Session> s = *session;
  auto params = std::make_shared<BodyParams>(std::move(*body));
  const bool posted =
      state->prep_executor->NewStrand()->Post([state, request, response, reactor, log, s, params] {
        if (request->measurements_size() > 0) {
          // The shape from the measurements: a few syntheses and measurements of the T-pose.
          ControlRequest controls;
          controls.values.insert(request->measurements().begin(), request->measurements().end());
          auto shaped = ShapeFromControls(*state->engine.synthesizer, controls);
          if (!shaped.ok()) {
            reactor->Finish(log->Done(ToGrpcStatus(Prefixed("measurements", shaped.status()))));
            return;
          }
          params->betas = shaped->shape.betas;
          params->part_betas = shaped->shape.part_betas;
          const std::vector<std::string>& names = state->engine.model->controls.names;
          for (size_t c = 0; c < names.size(); ++c)
            (*response->mutable_measured())[names[c]] = shaped->measured[c];
        }
        BodyMesh mesh;
        auto masks = state->engine.RenderBody(*params, s->rig().cameras, &mesh);
        if (!masks.ok()) {
          reactor->Finish(log->Done(ToGrpcStatus(masks.status())));
          return;
        }
        if (request->return_vertices()) {
          response->mutable_vertices()->Reserve(static_cast<int>(mesh.vertices.size()));
          for (int v = 0; v < mesh.vertices.rows(); ++v)
            for (int k = 0; k < 3; ++k) response->add_vertices(mesh.vertices(v, k));
        }
        for (int c = 0; c < s->rig().NumCameras(); ++c) {
          const Camera& cam = s->rig().cameras[c];
          v1::Silhouette* v = response->add_views();
          v->set_camera(cam.name);
          v->set_width(cam.width);
          v->set_height(cam.height);
          v->set_png(EncodePng((*masks)[c]));
          v->set_foreground_pixels(cv::countNonZero((*masks)[c]));
        }
        reactor->Finish(log->Done(Status::OK, absl::StrCat("session=", s->id())));
      });
  if (!posted) reactor->Finish(log->Done(ShuttingDown()));
  return reactor;
}

}  // namespace scape::server
