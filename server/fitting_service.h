#pragma once

// The gRPC service of scaped (scape/v1/fitting_service.proto): a thin class whose handlers check
// the caller, parse the request (proto/service_convert.h, server/request_validation.h) and hand the
// work to the daemon's executors (server/daemon_state.h). Design notes are in fitting_service.cc.

#include "scape/v1/fitting_service.grpc.pb.h"
#include "server/daemon_state.h"

namespace scape::server {

// Trailing metadata of StreamFit: the count of frames the stream accepted (decimal).
inline constexpr char kFramesAcceptedKey[] = "scape-frames-accepted";

class FittingService final : public v1::ScapeFitter::CallbackService {
 public:
  explicit FittingService(DaemonState* daemon) : d_(daemon) {}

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
  DaemonState* d_;
};

}  // namespace scape::server
