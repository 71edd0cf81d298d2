#pragma once

// The daemon's counters: requests and errors per RPC method with latency percentiles, frames
// fitted with fit-time percentiles and evaluations per second. Thread-safe; percentiles are over
// the most recent kRecentSamples values of each series.

#include <chrono>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "scape/v1/fitting_service.pb.h"

namespace scape::server {

// Samples each percentile is computed over: the most recent ones of the series.
inline constexpr int kRecentSamples = 4096;

// A ring of the kRecentSamples most recent samples with percentiles. Not thread-safe.
class RecentSamples {
 public:
  // Adds `value`, replacing the oldest once the ring is full.
  void Add(double value);
  // The q-quantile (q in [0, 1], nearest rank) of the samples held; 0 when there are none.
  double Quantile(double q) const;
  // The mean of the samples held; 0 when there are none.
  double Mean() const;

 private:
  std::vector<double> values_;
  size_t next_ = 0;
};

// The counters of one daemon (GetMetrics).
class Metrics {
 public:
  // Counters at zero; uptime counts from now.
  Metrics();

  // One finished request of `method` with its gRPC status code (0 = OK) and wall seconds.
  void RecordRequest(const std::string& method, int code, double seconds);
  // One finished frame fit: its seconds and evaluations, whether it stopped early (cancelled or
  // out of time) and whether it failed.
  void RecordFrame(double fit_seconds, int64_t evaluations, bool stopped, bool failed);
  // One call refused for capacity (RESOURCE_EXHAUSTED).
  void RecordRejected();

  // The counters as a message; the gauges (sessions, streams, queues) are the caller's to fill.
  void ToProto(v1::Metrics* out) const;

 private:
  struct Method {
    int64_t requests = 0;
    int64_t errors = 0;
    RecentSamples latency;
  };
  mutable std::mutex mu_;
  std::chrono::steady_clock::time_point start_;
  std::map<std::string, Method> methods_;
  int64_t frames_fitted_ = 0, frames_failed_ = 0, frames_stopped_ = 0;
  int64_t evaluations_ = 0;
  double fit_seconds_ = 0;
  RecentSamples fit_;
  int64_t rejected_ = 0;
};

}  // namespace scape::server
