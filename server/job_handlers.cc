#include "server/job_handlers.h"

#include <memory>
#include <mutex>

#include "absl/strings/str_cat.h"
#include "server/call_admission.h"
#include "server/call_log.h"
#include "server/fit_setup.h"
#include "server/grpc_status.h"
#include "server/job_manager.h"
#include "server/request_validation.h"
#include "server/session.h"

namespace scape::server {

using grpc::Status;
using grpc::StatusCode;

grpc::ServerUnaryReactor* HandleSubmitJob(DaemonState* state, grpc::CallbackServerContext* context,
                                          const v1::SubmitJobRequest* request, v1::Job* response) {
  auto log = std::make_shared<CallLog>(state, "SubmitJob", context);
  if (Status s = Admit(state, context, true); !s.ok()) return Reply(context, *log, s);
  auto setup = ParseFitSetup(state, request->has_rig(), request->rig(), request->options(),
                             request->start());
  absl::Status st = setup.status();
  if (st.ok()) st = CheckLabel(request->label(), "label");
  if (st.ok()) st = CheckFrameCount(state, request->frames_size());
  if (!st.ok()) return Reply(context, *log, ToGrpcStatus(st));
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  auto shared = std::make_shared<FitSetup>(std::move(*setup));
  const bool posted =
      state->prep_executor->NewStrand()->Post([state, request, response, reactor, log, shared] {
        auto frames = DecodeFrames(state, request->frames(), shared->rig);
        if (!frames.ok()) {
          reactor->Finish(log->Done(ToGrpcStatus(frames.status())));
          return;
        }
        auto job = std::make_shared<Job>();
        job->id = NewId("j-");
        job->label = request->label();
        job->rig = shared->rig;
        job->options = shared->options;
        job->fields = shared->fields;
        job->start = shared->start;
        job->frames_total = static_cast<int>(frames->size());
        job->frames = std::move(*frames);
        auto submitted = state->jobs->Submit(job);
        if (!submitted.ok()) {
          reactor->Finish(log->Done(ToGrpcStatus(submitted.status())));
          return;
        }
        {
          std::lock_guard<std::mutex> lock(job->mu);
          job->SnapshotLocked(response, false);
        }
        reactor->Finish(
            log->Done(Status::OK, absl::StrCat("job=", job->id, " frames=", job->frames_total)));
      });
  if (!posted) reactor->Finish(log->Done(ShuttingDown()));
  return reactor;
}

grpc::ServerUnaryReactor* HandleGetJob(DaemonState* state, grpc::CallbackServerContext* context,
                                       const v1::GetJobRequest* request, v1::Job* response) {
  CallLog log(state, "GetJob", context);
  if (Status s = Admit(state, context, false); !s.ok()) return Reply(context, log, s);
  if (absl::Status st = CheckId(request->job_id(), "job_id"); !st.ok())
    return Reply(context, log, ToGrpcStatus(st));
  auto job = state->jobs->Find(request->job_id());
  if (!job.ok()) return Reply(context, log, ToGrpcStatus(job.status()));
  {
    std::lock_guard<std::mutex> lock((*job)->mu);
    (*job)->SnapshotLocked(response, request->include_results());
  }
  return Reply(context, log, Status::OK, absl::StrCat("job=", request->job_id()));
}

grpc::ServerUnaryReactor* HandleCancelJob(DaemonState* state, grpc::CallbackServerContext* context,
                                          const v1::CancelJobRequest* request, v1::Job* response) {
  CallLog log(state, "CancelJob", context);
  if (Status s = Admit(state, context, false); !s.ok()) return Reply(context, log, s);
  if (absl::Status st = CheckId(request->job_id(), "job_id"); !st.ok())
    return Reply(context, log, ToGrpcStatus(st));
  auto job = state->jobs->Cancel(request->job_id());
  if (!job.ok()) return Reply(context, log, ToGrpcStatus(job.status()));
  *response = std::move(*job);
  return Reply(context, log, Status::OK, absl::StrCat("job=", request->job_id()));
}

grpc::ServerUnaryReactor* HandleListJobs(DaemonState* state, grpc::CallbackServerContext* context,
                                         const v1::ListJobsRequest* request,
                                         v1::ListJobsResponse* response) {
  CallLog log(state, "ListJobs", context);
  if (Status s = Admit(state, context, false); !s.ok()) return Reply(context, log, s);
  if (!v1::JobState_IsValid(request->state()))
    return Reply(
        context, log,
        Status(StatusCode::INVALID_ARGUMENT,
               absl::StrCat("state: ", static_cast<int>(request->state()), " is not a JobState")));
  for (v1::Job& j : state->jobs->List(request->state(), static_cast<int>(request->limit())))
    *response->add_jobs() = std::move(j);
  return Reply(context, log, Status::OK);
}

}  // namespace scape::server
