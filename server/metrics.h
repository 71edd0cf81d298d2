#pragma once

// The daemon's counters: requests and errors per RPC method with latency percentiles, frames
// fitted with fit-time percentiles and evaluations per second (GetMetrics), and the same as
// Prometheus counters and histograms (requests by method and status code, request and fit
// seconds in fixed buckets) for the daemon's HTTP metrics endpoint. Thread-safe; percentiles are
// over the most recent kRecentSamples values of each series.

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

// Cumulative counts of observations at or under each of fixed upper bounds, seconds, with their
// sum and count (a Prometheus histogram). Not thread-safe.
class Histogram {
 public:
  // Upper bounds of the buckets, seconds, increasing (the +Inf bucket is the count).
  static const std::vector<double>& Bounds();
  void Add(double seconds);
  // `name`_bucket{`labels`,le="…"}, `name`_sum and `name`_count lines (labels: `k="v",…` or "").
  void AppendPrometheus(const std::string& name, const std::string& labels, std::string* out) const;

 private:
  std::vector<int64_t> counts_ = std::vector<int64_t>(Bounds().size(), 0);  // not cumulative
  int64_t count_ = 0;
  double sum_ = 0;
};

// The counters of one daemon (GetMetrics and the Prometheus text exposition).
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
  // The counters and histograms in the Prometheus text format (with HELP and TYPE lines), every
  // name prefixed "scaped_"; the gauges are the caller's to add.
  void AppendPrometheus(std::string* out) const;

 private:
  struct Method {
    int64_t requests = 0;
    int64_t errors = 0;
    RecentSamples latency;
    std::map<int, int64_t> by_code;  // gRPC status code -> requests
    Histogram seconds;
  };
  mutable std::mutex mu_;
  std::chrono::steady_clock::time_point start_;
  std::map<std::string, Method> methods_;
  int64_t frames_fitted_ = 0, frames_failed_ = 0, frames_stopped_ = 0;
  int64_t evaluations_ = 0;
  double fit_seconds_ = 0;
  RecentSamples fit_;
  Histogram fit_histogram_;
  int64_t rejected_ = 0;
};

}  // namespace scape::server
