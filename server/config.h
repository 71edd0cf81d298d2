#pragma once

// The daemon's options (flags and config file of `scaped`; every field is one flag of the same
// name with dashes). Units: seconds and bytes.

#include <cstdint>
#include <string>

#include "absl/status/status.h"

namespace scape::server {

struct ServerConfig {
  // host:port to listen on; port 0 picks a free one (Daemon::port() tells which).
  std::string listen_address = "127.0.0.1:50051";
  // The model file loaded once at start (a model given to Daemon::Start directly wins).
  std::string model_path = "out/default.scape";
  // Silhouette renderer of the fits: "cpu" (the CPU rasterizer, fastest) or "osmesa".
  std::string renderer = "cpu";
  // Threads of the fitting executor: frames fitted at once, >= 1 (0 = one per core).
  int worker_threads = 0;
  // Threads that decode and check requests (PNG decoding, session set-up), >= 1.
  int prep_threads = 1;
  // Fits admitted at once (open StreamFit calls, Fit calls and running jobs together), >= 1;
  // beyond it streams and Fit calls get RESOURCE_EXHAUSTED and jobs wait in the queue.
  int max_concurrent_fits = 4;
  // Sessions open at once, >= 1; beyond it CreateSession gets RESOURCE_EXHAUSTED.
  int max_sessions = 64;
  // Largest request or response, bytes, >= 1 MiB.
  int64_t max_message_bytes = 64 << 20;
  // A session without a call for this long is closed, seconds, > 0.
  double idle_session_timeout_s = 600;
  // Frames a stream may have read but not yet answered; beyond, the daemon stops reading (HTTP/2
  // flow control then holds the client back), >= 1.
  int stream_queue_frames = 4;
  // Jobs waiting for a fit slot, >= 0 (beyond: RESOURCE_EXHAUSTED), and finished jobs kept for
  // GetJob (the oldest are forgotten first), >= 1.
  int max_queued_jobs = 64;
  int max_retained_jobs = 256;
  // Evaluating threads one frame's search may ask for (FitOptions.threads), >= 1 (0 = cores);
  // and the threads a request that does not say gets, in 1..max_fit_threads.
  int max_fit_threads = 0;
  int default_fit_threads = 1;
  // Request limits: frames per Fit or job, cameras per rig, image width/height, PNG bytes.
  int max_frames_per_request = 10000;
  int max_cameras = 64;
  int max_image_side = 8192;
  int64_t max_image_bytes = 16 << 20;
  // On SIGTERM/SIGINT: seconds in-flight work may take to finish before it is cancelled, >= 0.
  double shutdown_grace_s = 10;
  // TLS: server certificate chain and key (PEM files; both or neither). With a client CA, clients
  // must present a certificate it signed (mutual TLS).
  std::string tls_cert_file;
  std::string tls_key_file;
  std::string tls_client_ca_file;
  // A file whose first line is the token every call must carry as `authorization: Bearer <token>`
  // (health checks and reflection excepted). Empty: no token.
  std::string auth_token_file;
  // spdlog level (trace, debug, info, warn, error, critical, off) and format ("text" or "json").
  std::string log_level = "info";
  std::string log_format = "text";
  // host:port of the Prometheus metrics endpoint (GET /metrics over plain HTTP, no token; port 0
  // picks a free one: Daemon::metrics_port()); empty: none.
  std::string metrics_address;
  // When set, the bound port is written to this file once the daemon listens (for scripts that
  // start it on port 0).
  std::string port_file;

  // Checks every field; the message names the bad one (by its flag name).
  absl::Status Validate() const;
  // worker_threads and max_fit_threads with 0 resolved to the core count.
  int WorkerThreads() const;
  int MaxFitThreads() const;
};

}  // namespace scape::server
