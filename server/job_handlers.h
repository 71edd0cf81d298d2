#pragma once

// The service's job calls, but WatchJob (server/watch_job_reactor.h): SubmitJob, GetJob,
// CancelJob and ListJobs. Each handler admits the call, checks the request, hands it to the job
// manager and finishes the call; it returns the call's reactor.

#include <grpcpp/grpcpp.h>

#include "scape/v1/fitting_service.pb.h"
#include "server/daemon_state.h"

namespace scape::server {

// Parses the job, decodes its frames on the preparation executor and queues it (RESOURCE_EXHAUSTED
// when max_queued_jobs wait); the response is the job as submitted.
grpc::ServerUnaryReactor* HandleSubmitJob(DaemonState* state, grpc::CallbackServerContext* context,
                                          const v1::SubmitJobRequest* request, v1::Job* response);

// The job now, with its results when asked.
grpc::ServerUnaryReactor* HandleGetJob(DaemonState* state, grpc::CallbackServerContext* context,
                                       const v1::GetJobRequest* request, v1::Job* response);

// Cancels a queued or running job (FAILED_PRECONDITION once it ended); the response is the job
// after the request.
grpc::ServerUnaryReactor* HandleCancelJob(DaemonState* state, grpc::CallbackServerContext* context,
                                          const v1::CancelJobRequest* request, v1::Job* response);

// The jobs kept, newest first, optionally of one state and at most `limit`.
grpc::ServerUnaryReactor* HandleListJobs(DaemonState* state, grpc::CallbackServerContext* context,
                                         const v1::ListJobsRequest* request,
                                         v1::ListJobsResponse* response);

}  // namespace scape::server
