#include "server/call_admission.h"

namespace scape::server {

grpc::Status ShuttingDown() {
  return grpc::Status(grpc::StatusCode::UNAVAILABLE,
                      "scaped is shutting down: send the call to another server");
}

grpc::Status Admit(const DaemonState* state, const grpc::CallbackServerContext* context,
                   bool starts_work) {
  grpc::Status s = state->CheckAuth(context);
  if (s.ok() && starts_work && state->draining.load()) return ShuttingDown();
  return s;
}

}  // namespace scape::server
