// scaped: the fitting daemon. Options come from flags and, with --config, from a TOML/INI file
// whose keys are the flag names (flags given on the command line win). SIGTERM or SIGINT shuts it
// down gracefully (Daemon::Shutdown with --shutdown-grace); a second signal cuts the grace
// short. Exit codes: 0 after a shutdown, 2 for bad options, 1 when it cannot start.

#include <pthread.h>
#include <signal.h>

#include <cstdio>
#include <iostream>
#include <memory>
#include <thread>

#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include "server/daemon.h"
#include "server/log_format.h"

namespace {

// spdlog flag %* : the message and its key=value pairs as JSON members (JsonLogFields).
class JsonMessage final : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&,
              spdlog::memory_buf_t& dest) override {
    const std::string fields =
        scape::server::JsonLogFields(std::string_view(msg.payload.data(), msg.payload.size()));
    dest.append(fields.data(), fields.data() + fields.size());
  }
  std::unique_ptr<custom_flag_formatter> clone() const override {
    return std::make_unique<JsonMessage>();
  }
};

void SetUpLogging(const scape::server::ServerConfig& config) {
  auto logger = std::make_shared<spdlog::logger>(
      "scaped", std::make_shared<spdlog::sinks::stderr_color_sink_mt>());
  spdlog::register_logger(logger);
  spdlog::set_default_logger(logger);
  // The registry's formatter, so that loggers made later on these sinks (core's "scape", made on
  // first use) format as this one does, instead of resetting the sinks to spdlog's default.
  auto formatter = std::make_unique<spdlog::pattern_formatter>();
  if (config.log_format == "json")
    formatter->add_flag<JsonMessage>('*').set_pattern(
        R"({"time":"%Y-%m-%dT%H:%M:%S.%e%z","level":"%l","logger":"%n",%*})");
  else
    formatter->set_pattern("[%Y-%m-%d %H:%M:%S.%e] [%n] [%l] %v");
  spdlog::set_formatter(std::move(formatter));
  // Every logger (core's "scape" too, which shares these sinks) at the configured level.
  spdlog::set_level(spdlog::level::from_str(config.log_level));
}

}  // namespace

int main(int argc, char** argv) {
  scape::server::ServerConfig c;
  CLI::App app{"scaped: the scape fitting daemon (gRPC service scape.v1.ScapeFitter)"};
  app.set_config("--config", "", "TOML/INI file of options (keys are the flag names)");
  app.set_version_flag("--version", SCAPE_VERSION_STRING);
  app.add_option("--listen-address", c.listen_address, "host:port to listen on (port 0: any free)")
      ->capture_default_str();
  app.add_option("--model", c.model_path, "SCAPE model file (.scape), loaded once")
      ->capture_default_str();
  app.add_option("--renderer", c.renderer, "silhouette renderer: cpu or osmesa")
      ->capture_default_str();
  app.add_option("--worker-threads", c.worker_threads, "fitting threads (0: one per core)")
      ->capture_default_str();
  app.add_option("--prep-threads", c.prep_threads, "threads decoding and checking requests")
      ->capture_default_str();
  app.add_option("--max-concurrent-fits", c.max_concurrent_fits,
                 "streams, Fit calls and running jobs admitted at once")
      ->capture_default_str();
  app.add_option("--max-sessions", c.max_sessions, "sessions open at once")->capture_default_str();
  app.add_option("--max-message-bytes", c.max_message_bytes, "largest request or response, bytes")
      ->capture_default_str();
  app.add_option("--idle-session-timeout", c.idle_session_timeout_s,
                 "seconds without a call after which a session is closed")
      ->capture_default_str();
  app.add_option("--stream-queue-frames", c.stream_queue_frames,
                 "frames a stream may have read but not answered (back-pressure)")
      ->capture_default_str();
  app.add_option("--max-queued-jobs", c.max_queued_jobs, "jobs waiting for a fit slot")
      ->capture_default_str();
  app.add_option("--max-retained-jobs", c.max_retained_jobs, "finished jobs kept for GetJob")
      ->capture_default_str();
  app.add_option("--max-fit-threads", c.max_fit_threads,
                 "evaluating threads a request may ask for per frame (0: cores)")
      ->capture_default_str();
  app.add_option("--default-fit-threads", c.default_fit_threads,
                 "evaluating threads of a request that does not say")
      ->capture_default_str();
  app.add_option("--max-frames-per-request", c.max_frames_per_request, "frames per Fit or job")
      ->capture_default_str();
  app.add_option("--max-cameras", c.max_cameras, "cameras per rig")->capture_default_str();
  app.add_option("--max-image-side", c.max_image_side, "largest image width or height, pixels")
      ->capture_default_str();
  app.add_option("--max-image-bytes", c.max_image_bytes, "largest silhouette PNG, bytes")
      ->capture_default_str();
  app.add_option("--shutdown-grace", c.shutdown_grace_s,
                 "seconds in-flight work may take on SIGTERM before it is cancelled")
      ->capture_default_str();
  app.add_option("--tls-cert", c.tls_cert_file, "server certificate chain (PEM)");
  app.add_option("--tls-key", c.tls_key_file, "server private key (PEM)");
  app.add_option("--tls-client-ca", c.tls_client_ca_file,
                 "CA of client certificates (PEM): clients must present one (mutual TLS)");
  app.add_option("--auth-token-file", c.auth_token_file,
                 "file whose first line is the bearer token every call must carry");
  app.add_option("--log-level", c.log_level, "trace, debug, info, warn, error, critical, off")
      ->capture_default_str();
  app.add_option("--log-format", c.log_format, "text or json")->capture_default_str();
  app.add_option("--metrics-address", c.metrics_address,
                 "host:port of the Prometheus endpoint GET /metrics (plain HTTP; empty: none)");
  app.add_option("--port-file", c.port_file, "write the bound port to this file once listening");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  if (absl::Status s = c.Validate(); !s.ok()) {
    std::cerr << "scaped: error: " << s.message() << "\n";
    return 2;
  }
  SetUpLogging(c);

  // Signals are taken by sigwait below: block them in every thread the server starts.
  // A shell starts background jobs with SIGINT ignored, and an ignored signal is discarded even
  // while blocked: take both back to their default first.
  signal(SIGTERM, SIG_DFL);
  signal(SIGINT, SIG_DFL);
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  auto server = scape::server::Daemon::Start(c);
  if (!server.ok()) {
    std::cerr << "scaped: error: " << server.status().message() << "\n";
    return server.status().code() == absl::StatusCode::kInvalidArgument ? 2 : 1;
  }
  int signal_number = 0;
  sigwait(&signals, &signal_number);
  spdlog::get("scaped")->info("signal {} received",
                              signal_number == SIGTERM ? "SIGTERM" : "SIGINT");
  // A second signal during the grace period stops waiting for in-flight work.
  std::thread second([&] {
    int again = 0;
    sigwait(&signals, &again);
    spdlog::get("scaped")->warn("second signal: exiting without waiting for in-flight work");
    spdlog::shutdown();
    std::_Exit(1);
  });
  second.detach();
  (*server)->Shutdown(c.shutdown_grace_s);
  server->reset();
  spdlog::shutdown();
  return 0;
}
