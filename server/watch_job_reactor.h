#pragma once

// The reactor of a WatchJob call: one JobUpdate per change of the job, the last one when it ends.

#include <cstdint>
#include <memory>

#include <grpcpp/grpcpp.h>

#include "scape/v1/fitting_service.pb.h"
#include "server/call_log.h"
#include "server/daemon_state.h"
#include "server/job_manager.h"

namespace scape::server {

// Writes the job's state at once, then after every change (changes that come while a write is
// outstanding are folded into the next message); with include_results, each message carries the
// results not sent before. Finishes OK after the message that shows the job ended, CANCELLED when
// the call is cancelled. Its state lives under the job's mutex (see JobWatcher). Deletes itself
// when the call is done.
class WatchJobReactor final : public grpc::ServerWriteReactor<v1::JobUpdate>, public JobWatcher {
 public:
  // Starts the call; NOT_FOUND and the admission's errors finish it at once.
  WatchJobReactor(DaemonState* state, grpc::CallbackServerContext* context,
                  const v1::WatchJobRequest* request);

  Action OnJobChanged() override;
  void Act(Action a) override;
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

 private:
  // The next action (the job's mutex held).
  Action NextLocked();

  CallLog log_;
  const bool include_results_;
  std::shared_ptr<Job> job_;
  // Under job_->mu:
  v1::JobUpdate message_;
  bool writing_ = false, finished_ = false, cancelled_ = false, sent_terminal_ = false;
  bool dirty_ = true;
  size_t sent_results_ = 0;
  int64_t updates_ = 0;
  grpc::Status status_;
};

}  // namespace scape::server
