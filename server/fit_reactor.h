#pragma once

// The reactor of a Fit call: a private session whose frames are fitted one per task on its strand
// of the fitting executor; the last task finishes the call with every frame's result.

#include <atomic>
#include <memory>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "scape/v1/fitting_service.pb.h"
#include "server/call_log.h"
#include "server/daemon_state.h"
#include "server/fit_setup.h"
#include "server/request_validation.h"
#include "server/session.h"
#include "server/strand_executor.h"

namespace scape::server {

// Admits the call (token, shutdown, a fit slot: RESOURCE_EXHAUSTED when none is free), parses it,
// decodes its frames on the preparation executor, then fits them in order. Cancellation and the
// deadline stop the fit within one annealing layer. Deletes itself when the call is done.
class FitReactor final : public grpc::ServerUnaryReactor {
 public:
  // Starts the call; `request` and `response` are gRPC's and live until OnDone.
  FitReactor(DaemonState* state, grpc::CallbackServerContext* context,
             const v1::FitRequest* request, v1::FitResponse* response);

  void OnCancel() override;
  void OnDone() override;

 private:
  // On the preparation executor: decodes the frames and makes the session.
  void Prepare();
  // Fits frame i, then posts frame i + 1 (one task outstanding at a time, so a failed Post can
  // finish the call safely).
  void FitTask(size_t i);
  // Frees what the call holds and finishes it with `s` (CANCELLED after a cancellation,
  // RESOURCE_EXHAUSTED when the results exceed max_message_bytes).
  void Complete(grpc::Status s);

  DaemonState* state_;
  grpc::CallbackServerContext* context_;
  const v1::FitRequest* request_;
  v1::FitResponse* response_;
  CallLog log_;
  FitSetup setup_;
  bool slot_ = false;
  std::atomic<bool> cancel_{false};
  std::vector<DecodedFrame> frames_;
  std::shared_ptr<Session> session_;
  std::shared_ptr<StrandExecutor::Strand> strand_;
  SteadyClock::time_point started_at_;  // when the frames began decoding
  SteadyClock::time_point ready_at_;
};

}  // namespace scape::server
