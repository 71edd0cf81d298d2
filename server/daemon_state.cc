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

}  // namespace scape::server
