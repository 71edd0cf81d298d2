#include "server/metrics.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace scape::server {

void RecentSamples::Add(double value) {
  if (values_.size() < static_cast<size_t>(kRecentSamples)) {
    values_.push_back(value);
  } else {
    values_[next_] = value;
    next_ = (next_ + 1) % values_.size();
  }
}

double RecentSamples::Quantile(double q) const {
  if (values_.empty()) return 0;
  std::vector<double> v = values_;
  const size_t rank = static_cast<size_t>(
      std::clamp(std::ceil(q * static_cast<double>(v.size())) - 1, 0.0, double(v.size() - 1)));
  std::nth_element(v.begin(), v.begin() + rank, v.end());
  return v[rank];
}

double RecentSamples::Mean() const {
  if (values_.empty()) return 0;
  return std::accumulate(values_.begin(), values_.end(), 0.0) / static_cast<double>(values_.size());
}

Metrics::Metrics() : start_(std::chrono::steady_clock::now()) {}

void Metrics::RecordRequest(const std::string& method, int code, double seconds) {
  std::lock_guard<std::mutex> lock(mu_);
  Method& m = methods_[method];
  ++m.requests;
  if (code != 0) ++m.errors;
  m.latency.Add(seconds);
}

void Metrics::RecordFrame(double fit_seconds, int64_t evaluations, bool stopped, bool failed) {
  std::lock_guard<std::mutex> lock(mu_);
  if (failed) {
    ++frames_failed_;
    return;
  }
  ++frames_fitted_;
  if (stopped) ++frames_stopped_;
  evaluations_ += evaluations;
  fit_seconds_ += fit_seconds;
  fit_.Add(fit_seconds);
}

void Metrics::RecordRejected() {
  std::lock_guard<std::mutex> lock(mu_);
  ++rejected_;
}

void Metrics::ToProto(v1::Metrics* out) const {
  std::lock_guard<std::mutex> lock(mu_);
  out->set_uptime_s(
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count());
  for (const auto& [name, m] : methods_) {
    v1::MethodMetrics* mm = out->add_methods();
    mm->set_method(name);
    mm->set_requests(m.requests);
    mm->set_errors(m.errors);
    mm->set_latency_p50_s(m.latency.Quantile(0.5));
    mm->set_latency_p90_s(m.latency.Quantile(0.9));
    mm->set_latency_p99_s(m.latency.Quantile(0.99));
  }
  out->set_frames_fitted(frames_fitted_);
  out->set_frames_failed(frames_failed_);
  out->set_frames_stopped(frames_stopped_);
  out->set_fit_p50_s(fit_.Quantile(0.5));
  out->set_fit_p90_s(fit_.Quantile(0.9));
  out->set_fit_p99_s(fit_.Quantile(0.99));
  out->set_fit_mean_s(fit_.Mean());
  out->set_evaluations(evaluations_);
  out->set_evaluations_per_second(fit_seconds_ > 0 ? evaluations_ / fit_seconds_ : 0);
  out->set_rejected(rejected_);
}

}  // namespace scape::server
