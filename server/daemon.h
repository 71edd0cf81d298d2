#pragma once

// One scaped daemon in a process: it loads the model once, builds the daemon's state and executors,
// listens (with TLS and a token when configured) and serves the fitting service, grpc.health.v1 and
// reflection, until it shuts down. Tests start it in-process on port 0; `scaped` (scaped_main.cc)
// wraps it with flags and signals.

#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "absl/status/statusor.h"
#include "core/body/scape_model.h"
#include "core/fit/sequence_fitter.h"
#include "server/config.h"

namespace scape::server {

struct DaemonState;
class FittingService;
class MetricsEndpoint;

// The fit options a request's unset FitOptions fields take: SequenceFitOptions' defaults (those
// `scape fit` uses too) with `threads` evaluating threads per frame.
SequenceFitOptions DefaultFitOptions(int threads);

// The running daemon: owns the gRPC server, the fitting service, the daemon state and the reaper
// of idle sessions.
class Daemon {
 public:
  // Validates the config, loads the model (unless `model` is given), reads the TLS files and the
  // token, and starts listening. Errors name the flag or file at fault.
  static absl::StatusOr<std::unique_ptr<Daemon>> Start(
      const ServerConfig& config, std::shared_ptr<const ScapeModel> model = nullptr);
  ~Daemon();  // Shutdown(0) when not shut down yet

  // The port bound (the configured one, or the one picked for port 0).
  int port() const { return port_; }
  // The address clients use: the listen host with the bound port.
  std::string address() const;
  // The metrics endpoint's port; 0 without --metrics-address.
  int metrics_port() const;

  // Graceful shutdown: health turns NOT_SERVING, new calls are refused, streams stop accepting
  // frames and answer the ones they accepted, queued jobs are cancelled; in-flight work gets
  // `grace_s` seconds, then it is cancelled (fits stop within one annealing layer). Returns when
  // every call has ended and the executors are stopped. Idempotent.
  void Shutdown(double grace_s);

 private:
  Daemon() = default;

  std::unique_ptr<DaemonState> state_;
  std::unique_ptr<FittingService> service_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<MetricsEndpoint> metrics_;
  int port_ = 0;
  std::string host_;
  std::thread reaper_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool stopping_ = false;
  bool shut_down_ = false;
};

}  // namespace scape::server
