#include "server/daemon_state.h"

namespace scape::server {

grpc::Status DaemonState::CheckAuth(const grpc::CallbackServerContext* context) const {
  if (token.empty()) return grpc::Status::OK;
  const auto& md = context->client_metadata();
  const auto it = md.find("authorization");
  if (it == md.end())
    return grpc::Status(
        grpc::StatusCode::UNAUTHENTICATED,
        "authorization: missing; this daemon needs `authorization: Bearer <token>`");
  const std::string value(it->second.data(), it->second.size());
  const std::string want = "Bearer " + token;
  // Constant-time comparison of equal-length strings.
  unsigned char diff = value.size() == want.size() ? 0 : 1;
  for (size_t i = 0; i < value.size() && i < want.size(); ++i) diff |= value[i] ^ want[i];
  if (diff != 0)
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "authorization: wrong token");
  return grpc::Status::OK;
}

void DaemonState::FillGauges(v1::Metrics* out) {
  out->set_sessions_open(sessions.size());
  {
    std::lock_guard<std::mutex> lock(streams_mu);
    out->set_streams_open(static_cast<int>(streams.size()));
  }
  out->set_fits_admitted(slots.in_use());
  out->set_frames_running(fit_executor->running());
  out->set_frames_queued(fit_executor->queued());
  out->set_jobs_queued(jobs->queued());
  out->set_jobs_running(jobs->running());
}

}  // namespace scape::server
