#pragma once

// The state of one daemon that the service's handlers and reactors share.

#include <atomic>
#include <memory>
#include <mutex>
#include <set>
#include <string>

#include <grpcpp/grpcpp.h>

#include "server/config.h"
#include "server/fit_slots.h"
#include "server/job_manager.h"
#include "server/metrics.h"
#include "server/model_engine.h"
#include "server/session.h"
#include "server/strand_executor.h"

namespace scape::server {

// A stream that must stop accepting frames when the daemon shuts down.
class Drainable {
 public:
  virtual ~Drainable() = default;
  // Stops reading frames; the stream answers the ones it accepted, then ends. Called with
  // DaemonState::streams_mu held.
  virtual void Drain() = 0;
};

// Configuration, the model engine, sessions, jobs, the fitting and preparation executors, fit
// admission, metrics, the caller's token and the streams open now (for shutdown). Daemon builds it
// and owns it; the service's calls only borrow it.
struct DaemonState {
  explicit DaemonState(const ServerConfig& c)
      : config(c),
        sessions(c.max_sessions, c.idle_session_timeout_s),
        slots(c.max_concurrent_fits) {}

  ServerConfig config;
  ModelEngine engine;
  Metrics metrics;
  SessionManager sessions;
  FitSlots slots;
  // Runs the fits: one strand per session, Fit call or job (config.WorkerThreads() threads).
  std::unique_ptr<StrandExecutor> fit_executor;
  // Decodes and checks requests off gRPC's threads (config.prep_threads threads).
  std::unique_ptr<StrandExecutor> prep_executor;
  std::unique_ptr<JobManager> jobs;
  // The bearer token every call must carry; empty: calls need no token.
  std::string token;
  // True once shutdown began: calls that would start work are refused.
  std::atomic<bool> draining{false};

  std::mutex streams_mu;
  // The StreamFit calls open now (guarded by streams_mu).
  std::set<Drainable*> streams;

  // The gauges of `out` (sessions, streams, fit slots, running and queued frames and jobs) now.
  void FillGauges(v1::Metrics* out);

  // UNAUTHENTICATED unless the call carries `authorization: Bearer <token>` (when a token is set).
  grpc::Status CheckAuth(const grpc::CallbackServerContext* context) const;
};

}  // namespace scape::server
