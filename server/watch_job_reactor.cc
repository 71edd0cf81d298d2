#include "server/watch_job_reactor.h"

#include <mutex>

#include "absl/strings/str_cat.h"
#include "server/call_admission.h"
#include "server/grpc_status.h"
#include "server/request_validation.h"

namespace scape::server {

using grpc::Status;
using grpc::StatusCode;

WatchJobReactor::WatchJobReactor(DaemonState* state, grpc::CallbackServerContext* context,
                                 const v1::WatchJobRequest* request)
    : log_(state, "WatchJob", context), include_results_(request->include_results()) {
  Status s = Admit(state, context, false);
  if (s.ok()) s = ToGrpcStatus(CheckId(request->job_id(), "job_id"));
  if (s.ok()) {
    auto job = state->jobs->Find(request->job_id());
    s = ToGrpcStatus(job.status());
    if (s.ok()) job_ = *job;
  }
  if (!s.ok()) {
    Finish(log_.Done(s));
    return;
  }
  Action a;
  {
    std::lock_guard<std::mutex> lock(job_->mu);
    job_->watchers.insert(this);
    a = NextLocked();
  }
  Act(a);
}

JobWatcher::Action WatchJobReactor::OnJobChanged() {
  dirty_ = true;
  return NextLocked();
}

void WatchJobReactor::Act(Action a) {
  if (a == Action::kWrite) StartWrite(&message_);
  if (a == Action::kFinish)
    Finish(log_.Done(status_, absl::StrCat("job=", job_->id, " updates=", updates_)));
}

void WatchJobReactor::OnWriteDone(bool ok) {
  Action a;
  {
    std::lock_guard<std::mutex> lock(job_->mu);
    writing_ = false;
    if (!ok) cancelled_ = true;
    a = NextLocked();
  }
  Act(a);
}

void WatchJobReactor::OnCancel() {
  if (!job_) return;
  Action a;
  {
    std::lock_guard<std::mutex> lock(job_->mu);
    cancelled_ = true;
    a = NextLocked();
  }
  Act(a);
}

void WatchJobReactor::OnDone() {
  if (job_) {
    std::lock_guard<std::mutex> lock(job_->mu);
    job_->watchers.erase(this);
  }
  delete this;
}

JobWatcher::Action WatchJobReactor::NextLocked() {
  if (finished_ || writing_) return Action::kNone;
  if (cancelled_ || sent_terminal_) {
    finished_ = true;
    status_ = cancelled_ ? Status(StatusCode::CANCELLED, "the watch was cancelled") : Status::OK;
    return Action::kFinish;
  }
  if (!dirty_) return Action::kNone;
  dirty_ = false;
  message_.Clear();
  job_->SnapshotLocked(message_.mutable_job(), false);
  if (include_results_)
    for (; sent_results_ < job_->results.size(); ++sent_results_)
      *message_.add_new_results() = job_->results[sent_results_];
  sent_terminal_ = job_->TerminalLocked();
  writing_ = true;
  ++updates_;
  return Action::kWrite;
}

}  // namespace scape::server
