#pragma once

// The state of one daemon that the service's handlers share: configuration, the engine (model,
// renderer), sessions, jobs, the fitting and preparation executors, fit admission, metrics and the
// streams open now (for shutdown).

#include <atomic>
#include <memory>
#include <mutex>
#include <set>
#include <string>

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "server/config.h"
#include "server/fit_slots.h"
#include "server/job_manager.h"
#include "server/metrics.h"
#include "server/session.h"
#include "server/strand_executor.h"

namespace scape::server {

// Trailing metadata of StreamFit: the count of frames the stream accepted.
inline constexpr char kFramesAcceptedKey[] = "scape-frames-accepted";

// The one conversion of core statuses into gRPC ones (codes are numbered alike).
inline grpc::Status ToGrpcStatus(const absl::Status& s) {
  return grpc::Status(static_cast<grpc::StatusCode>(s.code()), std::string(s.message()));
}

// A stream that must stop accepting frames when the daemon shuts down.
class Drainable {
 public:
  virtual ~Drainable() = default;
  virtual void Drain() = 0;
};

struct Daemon {
  explicit Daemon(const ServerConfig& c)
      : config(c),
        sessions(c.max_sessions, c.idle_session_timeout_s),
        slots(c.max_concurrent_fits) {}

  ServerConfig config;
  Engine engine;
  Metrics metrics;
  SessionManager sessions;
  FitSlots slots;
  std::unique_ptr<StrandExecutor> fit_pool;
  std::unique_ptr<StrandExecutor> prep_pool;
  std::unique_ptr<JobManager> jobs;
  std::string token;  // empty: calls need no token
  std::atomic<bool> draining{false};

  std::mutex streams_mu;
  std::set<Drainable*> streams;

  // UNAUTHENTICATED unless the call carries `authorization: Bearer <token>` (when a token is set).
  grpc::Status CheckAuth(const grpc::CallbackServerContext* context) const;
};

}  // namespace scape::server
