#pragma once

// The daemon's metrics for Prometheus: GET /metrics on `--metrics-address` answers the text
// exposition format 0.0.4 (request counts and latency histograms by method and status, frames,
// evaluations, sessions, streams, fit slots, queues, build info). Plain HTTP without the token:
// bind it to an address only the cluster's scrapers reach.

#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "absl/status/statusor.h"

namespace httplib {
class Server;
}

namespace scape::server {

struct DaemonState;

// Every metric of the daemon in the Prometheus text format: Metrics' counters and histograms,
// the gauges of `state` now, and scaped_build_info.
std::string PrometheusText(DaemonState* state);

// An HTTP server answering GET /metrics with `render()` (other paths: 404) on its own threads.
class MetricsEndpoint {
 public:
  // Listens on `address` ("host:port"; port 0 picks a free one). Errors name --metrics-address.
  static absl::StatusOr<std::unique_ptr<MetricsEndpoint>> Start(
      const std::string& address, std::function<std::string()> render);
  ~MetricsEndpoint();  // Stop()

  // The port bound.
  int port() const { return port_; }
  // Stops listening and joins the server's threads. Idempotent.
  void Stop();

 private:
  MetricsEndpoint() = default;
  std::unique_ptr<httplib::Server> http_;
  std::thread thread_;
  int port_ = 0;
};

}  // namespace scape::server
