#include "server/config.h"

#include <cmath>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/util/status_macros.h"
#include "render/renderer_factory.h"

namespace scape::server {
namespace {

absl::Status Bad(const char* flag, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat("--", flag, ": ", what));
}

int Cores() { return std::max(1u, std::thread::hardware_concurrency()); }

}  // namespace

int ServerConfig::WorkerThreads() const { return worker_threads > 0 ? worker_threads : Cores(); }
int ServerConfig::MaxFitThreads() const { return max_fit_threads > 0 ? max_fit_threads : Cores(); }

absl::Status ServerConfig::Validate() const {
  if (listen_address.empty()) return Bad("listen-address", "empty");
  SCAPE_RETURN_IF_ERROR(CheckRendererName(renderer, "--renderer"));
  if (worker_threads < 0 || worker_threads > 1024) return Bad("worker-threads", "not in 0..1024");
  if (prep_threads < 1 || prep_threads > 64) return Bad("prep-threads", "not in 1..64");
  if (max_concurrent_fits < 1) return Bad("max-concurrent-fits", "must be >= 1");
  if (max_sessions < 1) return Bad("max-sessions", "must be >= 1");
  if (max_message_bytes < (1 << 20) || max_message_bytes > INT32_MAX)
    return Bad("max-message-bytes", "not in 1 MiB..2 GiB");
  if (!(idle_session_timeout_s > 0) || !std::isfinite(idle_session_timeout_s))
    return Bad("idle-session-timeout", "must be a finite number of seconds > 0");
  if (stream_queue_frames < 1 || stream_queue_frames > 1024)
    return Bad("stream-queue-frames", "not in 1..1024");
  if (max_queued_jobs < 0) return Bad("max-queued-jobs", "must be >= 0");
  if (max_retained_jobs < 1) return Bad("max-retained-jobs", "must be >= 1");
  if (max_fit_threads < 0 || max_fit_threads > 1024)
    return Bad("max-fit-threads", "not in 0..1024");
  if (default_fit_threads < 1 || default_fit_threads > MaxFitThreads())
    return Bad("default-fit-threads", absl::StrCat("not in 1..", MaxFitThreads()));
  if (max_frames_per_request < 1) return Bad("max-frames-per-request", "must be >= 1");
  if (max_cameras < 1 || max_cameras > 1024) return Bad("max-cameras", "not in 1..1024");
  if (max_image_side < 1 || max_image_side > 65535) return Bad("max-image-side", "not in 1..65535");
  if (max_image_bytes < 1) return Bad("max-image-bytes", "must be >= 1");
  if (!(shutdown_grace_s >= 0) || !std::isfinite(shutdown_grace_s))
    return Bad("shutdown-grace", "must be a finite number of seconds >= 0");
  if (tls_cert_file.empty() != tls_key_file.empty())
    return Bad("tls-cert", "--tls-cert and --tls-key go together");
  if (!tls_client_ca_file.empty() && tls_cert_file.empty())
    return Bad("tls-client-ca", "mutual TLS needs --tls-cert and --tls-key too");
  if (log_format != "text" && log_format != "json")
    return Bad("log-format", absl::StrCat("\"", log_format, "\" is not text or json"));
  return absl::OkStatus();
}

}  // namespace scape::server
