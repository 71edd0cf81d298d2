#pragma once

// The gRPC service of scaped (scape/v1/fitting_service.proto), on gRPC's callback API.
//
// The synchronous API runs each call on a thread of gRPC's own pool for the call's whole life: a
// stream that fits frames for minutes would pin one of those threads, and fitting on them would
// make gRPC's pool the fitting pool, sized by gRPC, not by the daemon. With the callback API no
// thread belongs to a call: handlers and reactions return at once, and the work goes to the
// daemon's two strand executors (server/strand_executor.h):
//   - the preparation executor decodes and checks frames (PNG decoding, session set-up), off
//     gRPC's threads, since the gRPC guidance is that reactions never block;
//   - the fitting executor (worker_threads) runs the fits: a session's frames one at a time on its
//     strand (tracking needs the previous frame), sessions in parallel, round robin.
// Reactions only move messages and flags under a per-call mutex, and every Start*/Finish is issued
// after that mutex is released (a reaction may run on another thread as soon as it is issued).
// Back-pressure: a stream holds at most stream_queue_frames frames read but not answered
// (server/stream_fit_flow.h). Admission: at most max_concurrent_fits streams, Fit calls and running
// jobs (server/fit_slots.h); beyond, RESOURCE_EXHAUSTED (jobs wait in their queue). Cancellation
// and deadlines set the call's cancel flag, which the search checks between evaluations: the fit
// stops within one annealing layer and frees its worker.

#include <grpcpp/grpcpp.h>

#include "scape/v1/fitting_service.grpc.pb.h"
#include "server/daemon_state.h"

namespace scape::server {

// Trailing metadata of StreamFit: the count of frames the stream accepted (decimal).
inline constexpr char kFramesAcceptedKey[] = "scape-frames-accepted";

// A thin class: each method hands its call to a handler (server/info_handlers.h,
// server/session_handlers.h, server/job_handlers.h) or to a reactor (server/fit_reactor.h,
// server/stream_fit_reactor.h, server/watch_job_reactor.h), which admits the caller, parses the
// request (proto/service_convert.h, server/request_validation.h) and works on the daemon's state.
class FittingService final : public v1::ScapeFitter::CallbackService {
 public:
  // `state` outlives the service.
  explicit FittingService(DaemonState* state) : state_(state) {}

  grpc::ServerUnaryReactor* GetModelInfo(grpc::CallbackServerContext* context,
                                         const v1::GetModelInfoRequest* request,
                                         v1::ModelInfo* response) override;
  grpc::ServerUnaryReactor* CreateSession(grpc::CallbackServerContext* context,
                                          const v1::CreateSessionRequest* request,
                                          v1::Session* response) override;
  grpc::ServerUnaryReactor* CloseSession(grpc::CallbackServerContext* context,
                                         const v1::CloseSessionRequest* request,
                                         v1::CloseSessionResponse* response) override;
  grpc::ServerBidiReactor<v1::StreamFitRequest, v1::StreamFitResponse>* StreamFit(
      grpc::CallbackServerContext* context) override;
  grpc::ServerUnaryReactor* Fit(grpc::CallbackServerContext* context, const v1::FitRequest* request,
                                v1::FitResponse* response) override;
  grpc::ServerUnaryReactor* SubmitJob(grpc::CallbackServerContext* context,
                                      const v1::SubmitJobRequest* request,
                                      v1::Job* response) override;
  grpc::ServerUnaryReactor* GetJob(grpc::CallbackServerContext* context,
                                   const v1::GetJobRequest* request, v1::Job* response) override;
  grpc::ServerWriteReactor<v1::JobUpdate>* WatchJob(grpc::CallbackServerContext* context,
                                                    const v1::WatchJobRequest* request) override;
  grpc::ServerUnaryReactor* CancelJob(grpc::CallbackServerContext* context,
                                      const v1::CancelJobRequest* request,
                                      v1::Job* response) override;
  grpc::ServerUnaryReactor* ListJobs(grpc::CallbackServerContext* context,
                                     const v1::ListJobsRequest* request,
                                     v1::ListJobsResponse* response) override;
  grpc::ServerUnaryReactor* Render(grpc::CallbackServerContext* context,
                                   const v1::RenderRequest* request,
                                   v1::RenderResponse* response) override;
  grpc::ServerUnaryReactor* GetMetrics(grpc::CallbackServerContext* context,
                                       const v1::GetMetricsRequest* request,
                                       v1::Metrics* response) override;

 private:
  DaemonState* state_;
};

}  // namespace scape::server
