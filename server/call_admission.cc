#include "server/call_admission.h"

#include "absl/strings/str_cat.h"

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

grpc::Status TakeFitSlot(DaemonState* state, bool* taken) {
  *taken = state->slots.TryAcquire();
  if (*taken) return grpc::Status::OK;
  return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                      absl::StrCat("max_concurrent_fits (", state->slots.max(),
                                   ") fits are running: retry later"));
}

}  // namespace scape::server
