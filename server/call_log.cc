#include "server/call_log.h"

#include <chrono>

#include "absl/status/status.h"

namespace scape::server {
namespace {

std::string CodeName(grpc::StatusCode code) {
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(code));
}

}  // namespace

double SecondsSince(SteadyClock::time_point t) {
  return std::chrono::duration<double>(SteadyClock::now() - t).count();
}

CallLog::CallLog(DaemonState* state, const char* method, const grpc::CallbackServerContext* context)
    : state_(state), method_(method), peer_(context->peer()), start_(SteadyClock::now()) {}

grpc::Status CallLog::Done(const grpc::Status& status, const std::string& details) {
  const double seconds = SecondsSince(start_);
  state_->metrics.RecordRequest(method_, status.error_code(), seconds);
  if (status.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) state_->metrics.RecordRejected();
  const std::string extra = details.empty() ? "" : " " + details;
  if (status.ok())
    Log()->info("rpc={} peer={} status=OK seconds={:.3f}{}", method_, peer_, seconds, extra);
  else
    Log()->warn("rpc={} peer={} status={} seconds={:.3f}{} error=\"{}\"", method_, peer_,
                CodeName(status.error_code()), seconds, extra, status.error_message());
  return status;
}

grpc::ServerUnaryReactor* Reply(grpc::CallbackServerContext* context, CallLog& log,
                                const grpc::Status& status, const std::string& details) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  reactor->Finish(log.Done(status, details));
  return reactor;
}

}  // namespace scape::server
