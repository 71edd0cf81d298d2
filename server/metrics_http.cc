#include "server/metrics_http.h"

#include <chrono>

#include "absl/strings/str_cat.h"
#include "core/util/host_port.h"
#include "server/daemon_state.h"

// Last: <resolv.h>, which httplib includes, defines `_res`, a name Eigen's headers use.
#include <httplib.h>

#ifndef SCAPE_VERSION
#error "SCAPE_VERSION must be defined"
#endif

namespace scape::server {
namespace {

void Gauge(std::string* out, const char* name, const char* help, double value) {
  absl::StrAppend(out, "# HELP ", name, " ", help, "\n# TYPE ", name, " gauge\n", name, " ", value,
                  "\n");
}

// A label value escaped as the exposition format wants (backslash, quote, newline).
std::string LabelValue(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '\\' || c == '"') out.push_back('\\');
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out.push_back(c);
  }
  return out;
}

}  // namespace

std::string PrometheusText(DaemonState* state) {
  std::string out;
  absl::StrAppend(&out,
                  "# HELP scaped_build_info The daemon's version, renderer and model (always 1).\n"
                  "# TYPE scaped_build_info gauge\n"
                  "scaped_build_info{version=\"",
                  LabelValue(SCAPE_VERSION), "\",renderer=\"",
                  LabelValue(state->engine.renderer_name), "\",model=\"",
                  LabelValue(state->engine.model_path), "\",vertices=\"",
                  state->engine.model->NumVertices(), "\"} 1\n");
  state->metrics.AppendPrometheus(&out);
  v1::Metrics m;
  state->FillGauges(&m);
  Gauge(&out, "scaped_sessions_open", "Sessions open now.", m.sessions_open());
  Gauge(&out, "scaped_sessions_max", "Sessions the daemon admits at once.",
        state->config.max_sessions);
  Gauge(&out, "scaped_streams_open", "StreamFit calls open now.", m.streams_open());
  Gauge(&out, "scaped_fits_admitted", "Fit slots in use (streams, Fit calls, running jobs).",
        m.fits_admitted());
  Gauge(&out, "scaped_fits_max", "Fit slots (max_concurrent_fits).",
        state->config.max_concurrent_fits);
  Gauge(&out, "scaped_frames_running", "Frames being fitted now.", m.frames_running());
  Gauge(&out, "scaped_frames_queued", "Frames waiting for a fitting thread (queue depth).",
        m.frames_queued());
  Gauge(&out, "scaped_jobs_queued", "Jobs waiting for a fit slot.", m.jobs_queued());
  Gauge(&out, "scaped_jobs_running", "Jobs running now.", m.jobs_running());
  Gauge(&out, "scaped_draining", "1 while the daemon shuts down (refusing new work).",
        state->draining.load() ? 1 : 0);
  return out;
}

absl::StatusOr<std::unique_ptr<MetricsEndpoint>> MetricsEndpoint::Start(
    const std::string& address, std::function<std::string()> render) {
  std::string host, digits;
  if (!SplitHostPort(address, &host, &digits))
    return absl::InvalidArgumentError(
        absl::StrCat("--metrics-address: \"", address, "\" is not host:port"));
  const int port = digits.size() <= 5 ? std::stoi(digits) : 65536;
  if (port > 65535)
    return absl::InvalidArgumentError(
        absl::StrCat("--metrics-address: \"", address, "\" has no port in 0..65535"));
  std::unique_ptr<MetricsEndpoint> e(new MetricsEndpoint());
  e->http_ = std::make_unique<httplib::Server>();
  e->http_->Get("/metrics", [render](const httplib::Request&, httplib::Response& res) {
    res.set_content(render(), "text/plain; version=0.0.4; charset=utf-8");
  });
  e->http_->set_read_timeout(5, 0);
  e->http_->set_write_timeout(5, 0);
  e->http_->set_payload_max_length(1 << 16);
  if (port == 0) {
    e->port_ = e->http_->bind_to_any_port(host);
  } else {
    e->port_ = e->http_->bind_to_port(host, port) ? port : -1;
  }
  if (e->port_ <= 0)
    return absl::UnavailableError(absl::StrCat("--metrics-address: cannot listen on ", address));
  httplib::Server* http = e->http_.get();
  e->thread_ = std::thread([http] { http->listen_after_bind(); });
  // Until it runs, stop() would not stop it (and Stop() would wait for ever).
  for (int i = 0; i < 5000 && !http->is_running(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  return e;
}

MetricsEndpoint::~MetricsEndpoint() { Stop(); }

void MetricsEndpoint::Stop() {
  if (http_) http_->stop();
  if (thread_.joinable()) thread_.join();
}

}  // namespace scape::server
