#pragma once

// The reactor of a StreamFit call: the gRPC side of a stream whose flow is a StreamFitFlow.

#include <atomic>
#include <memory>
#include <mutex>

#include <grpcpp/grpcpp.h>

#include "scape/v1/fitting_service.pb.h"
#include "server/call_log.h"
#include "server/daemon_state.h"
#include "server/request_validation.h"
#include "server/session.h"
#include "server/strand_executor.h"
#include "server/stream_fit_flow.h"

namespace scape::server {

// Admits the stream (token, shutdown, a fit slot: RESOURCE_EXHAUSTED when none is free), then per
// message: on the stream's preparation strand, attaches the session the first message names (one
// stream per session) and checks and decodes the frame; on the session's fitting strand, fits it;
// results are written back in order. Reactions only change the flow under mu_, and every
// Start*/Finish is issued after mu_ is released. Registered with the daemon for Drain while open.
// Deletes itself when the call is done.
class StreamFitReactor final
    : public grpc::ServerBidiReactor<v1::StreamFitRequest, v1::StreamFitResponse>,
      public Drainable {
 public:
  StreamFitReactor(DaemonState* state, grpc::CallbackServerContext* context);

  // The reaction runs on the preparation strand (counted pending, so the stream cannot end before
  // it).
  void Drain() override;
  void OnReadDone(bool ok) override;
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

 private:
  // Runs `change` under mu_ and returns what to do next.
  template <typename F>
  StreamFitFlow::Actions Locked(F&& change) {
    std::lock_guard<std::mutex> lock(mu_);
    change();
    return flow_.Next();
  }
  // Cancels the flow and the fit running now (mu_ held).
  void Cancel();
  // Issues the decided operations; Finish last (after it `this` may be gone).
  void Act(StreamFitFlow::Actions a);
  // On the stream's preparation strand: the session (first message) and the frame numbered k.
  void Prepare(const v1::StreamFitRequest& request, int64_t k);
  // On the session's fitting strand.
  void FitTask(const DecodedFrame& frame, SteadyClock::time_point accepted_at);

  DaemonState* state_;
  grpc::CallbackServerContext* context_;
  CallLog log_;
  bool slot_ = false, registered_ = false;
  std::shared_ptr<StrandExecutor::Strand> prep_;
  std::atomic<bool> cancel_{false};

  std::mutex mu_;
  StreamFitFlow flow_;
  v1::StreamFitRequest read_buf_;
  bool attached_ = false;
  std::shared_ptr<Session> session_;
};

}  // namespace scape::server
