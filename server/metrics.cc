#include "server/metrics.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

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

const std::vector<double>& Histogram::Bounds() {
  static const std::vector<double> bounds = {0.001, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5,
                                             1,     2.5,   5,    10,    30,   60,  120,  300};
  return bounds;
}

void Histogram::Add(double seconds) {
  const std::vector<double>& b = Bounds();
  const size_t i = std::lower_bound(b.begin(), b.end(), seconds) - b.begin();
  if (i < counts_.size()) ++counts_[i];
  ++count_;
  sum_ += seconds;
}

void Histogram::AppendPrometheus(const std::string& name, const std::string& labels,
                                 std::string* out) const {
  const std::string sep = labels.empty() ? "" : ",";
  int64_t cumulative = 0;
  for (size_t i = 0; i < counts_.size(); ++i) {
    cumulative += counts_[i];
    absl::StrAppend(out, name, "_bucket{", labels, sep, "le=\"", absl::StrFormat("%g", Bounds()[i]),
                    "\"} ", cumulative, "\n");
  }
  absl::StrAppend(out, name, "_bucket{", labels, sep, "le=\"+Inf\"} ", count_, "\n");
  const std::string braces = labels.empty() ? "" : absl::StrCat("{", labels, "}");
  absl::StrAppend(out, name, "_sum", braces, " ", absl::StrFormat("%.9g", sum_), "\n");
  absl::StrAppend(out, name, "_count", braces, " ", count_, "\n");
}

Metrics::Metrics() : start_(std::chrono::steady_clock::now()) {}

void Metrics::RecordRequest(const std::string& method, int code, double seconds) {
  std::lock_guard<std::mutex> lock(mu_);
  Method& m = methods_[method];
  ++m.requests;
  if (code != 0) ++m.errors;
  m.latency.Add(seconds);
  ++m.by_code[code];
  m.seconds.Add(seconds);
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
  fit_histogram_.Add(fit_seconds);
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

void Metrics::AppendPrometheus(std::string* out) const {
  std::lock_guard<std::mutex> lock(mu_);
  const auto header = [out](const char* name, const char* type, const char* help) {
    absl::StrAppend(out, "# HELP ", name, " ", help, "\n# TYPE ", name, " ", type, "\n");
  };
  header("scaped_requests_total", "counter",
         "Finished calls of the fitting service by method and gRPC status code.");
  for (const auto& [name, m] : methods_)
    for (const auto& [code, n] : m.by_code)
      absl::StrAppend(out, "scaped_requests_total{method=\"", name, "\",code=\"",
                      absl::StatusCodeToString(static_cast<absl::StatusCode>(code)), "\"} ", n,
                      "\n");
  header("scaped_request_duration_seconds", "histogram",
         "Wall seconds of the fitting service's calls by method (a stream: its whole life).");
  for (const auto& [name, m] : methods_)
    m.seconds.AppendPrometheus("scaped_request_duration_seconds",
                               absl::StrCat("method=\"", name, "\""), out);
  header("scaped_rejected_total", "counter", "Calls refused for capacity (RESOURCE_EXHAUSTED).");
  absl::StrAppend(out, "scaped_rejected_total ", rejected_, "\n");
  header("scaped_frames_total", "counter",
         "Frames fitted by outcome: ok, stopped (cancelled or out of time: the best body so far), "
         "failed.");
  absl::StrAppend(out, "scaped_frames_total{outcome=\"ok\"} ", frames_fitted_ - frames_stopped_,
                  "\n");
  absl::StrAppend(out, "scaped_frames_total{outcome=\"stopped\"} ", frames_stopped_, "\n");
  absl::StrAppend(out, "scaped_frames_total{outcome=\"failed\"} ", frames_failed_, "\n");
  header("scaped_frame_fit_seconds", "histogram", "Seconds of each fitted frame's fit.");
  fit_histogram_.AppendPrometheus("scaped_frame_fit_seconds", "", out);
  header("scaped_evaluations_total", "counter", "Body hypotheses evaluated by the fits.");
  absl::StrAppend(out, "scaped_evaluations_total ", evaluations_, "\n");
  header("scaped_evaluations_per_second", "gauge",
         "Evaluations per second of fitting (all evaluations over all fit seconds).");
  absl::StrAppend(out, "scaped_evaluations_per_second ",
                  absl::StrFormat("%.6g", fit_seconds_ > 0 ? evaluations_ / fit_seconds_ : 0.0),
                  "\n");
  header("scaped_uptime_seconds", "gauge", "Seconds since the daemon started.");
  absl::StrAppend(
      out, "scaped_uptime_seconds ",
      absl::StrFormat(
          "%.3f", std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count()),
      "\n");
}

}  // namespace scape::server
