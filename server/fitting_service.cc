#include "server/fitting_service.h"

#include "server/fit_reactor.h"
#include "server/info_handlers.h"
#include "server/job_handlers.h"
#include "server/session_handlers.h"
#include "server/stream_fit_reactor.h"
#include "server/watch_job_reactor.h"

namespace scape::server {

grpc::ServerUnaryReactor* FittingService::GetModelInfo(grpc::CallbackServerContext* context,
                                                       const v1::GetModelInfoRequest* request,
                                                       v1::ModelInfo* response) {
  return HandleGetModelInfo(state_, context, request, response);
}

grpc::ServerUnaryReactor* FittingService::CreateSession(grpc::CallbackServerContext* context,
                                                        const v1::CreateSessionRequest* request,
                                                        v1::Session* response) {
  return HandleCreateSession(state_, context, request, response);
}

grpc::ServerUnaryReactor* FittingService::CloseSession(grpc::CallbackServerContext* context,
                                                       const v1::CloseSessionRequest* request,
                                                       v1::CloseSessionResponse* response) {
  return HandleCloseSession(state_, context, request, response);
}

grpc::ServerBidiReactor<v1::StreamFitRequest, v1::StreamFitResponse>* FittingService::StreamFit(
    grpc::CallbackServerContext* context) {
  return new StreamFitReactor(state_, context);
}

grpc::ServerUnaryReactor* FittingService::Fit(grpc::CallbackServerContext* context,
                                              const v1::FitRequest* request,
                                              v1::FitResponse* response) {
  return new FitReactor(state_, context, request, response);
}

grpc::ServerUnaryReactor* FittingService::SubmitJob(grpc::CallbackServerContext* context,
                                                    const v1::SubmitJobRequest* request,
                                                    v1::Job* response) {
  return HandleSubmitJob(state_, context, request, response);
}

grpc::ServerUnaryReactor* FittingService::GetJob(grpc::CallbackServerContext* context,
                                                 const v1::GetJobRequest* request,
                                                 v1::Job* response) {
  return HandleGetJob(state_, context, request, response);
}

grpc::ServerWriteReactor<v1::JobUpdate>* FittingService::WatchJob(
    grpc::CallbackServerContext* context, const v1::WatchJobRequest* request) {
  return new WatchJobReactor(state_, context, request);
}

grpc::ServerUnaryReactor* FittingService::CancelJob(grpc::CallbackServerContext* context,
                                                    const v1::CancelJobRequest* request,
                                                    v1::Job* response) {
  return HandleCancelJob(state_, context, request, response);
}

grpc::ServerUnaryReactor* FittingService::ListJobs(grpc::CallbackServerContext* context,
                                                   const v1::ListJobsRequest* request,
                                                   v1::ListJobsResponse* response) {
  return HandleListJobs(state_, context, request, response);
}

grpc::ServerUnaryReactor* FittingService::Render(grpc::CallbackServerContext* context,
                                                 const v1::RenderRequest* request,
                                                 v1::RenderResponse* response) {
  return HandleRender(state_, context, request, response);
}

grpc::ServerUnaryReactor* FittingService::GetMetrics(grpc::CallbackServerContext* context,
                                                     const v1::GetMetricsRequest* request,
                                                     v1::Metrics* response) {
  return HandleGetMetrics(state_, context, request, response);
}

}  // namespace scape::server
