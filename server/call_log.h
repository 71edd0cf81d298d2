#pragma once

// The request log line and the request metrics of one call of the fitting service.

#include <string>

#include <grpcpp/grpcpp.h>

#include "server/daemon_state.h"
#include "server/session.h"

namespace scape::server {

// Seconds from `t` to now.
double SecondsSince(SteadyClock::time_point t);

// One call's outcome, logged (`rpc=<method> peer=<peer> status=<code> seconds=<s> [details]`) and
// counted in the daemon's metrics (RESOURCE_EXHAUSTED also as a rejection). The clock starts when
// the CallLog is made.
class CallLog {
 public:
  // `method` is the RPC's name and must outlive the log.
  CallLog(DaemonState* state, const char* method, const grpc::CallbackServerContext* context);

  // Records the outcome, with `details` ("key=value …") appended to the log line; returns `status`
  // for Finish.
  grpc::Status Done(const grpc::Status& status, const std::string& details = {});

 private:
  DaemonState* state_;
  const char* method_;
  std::string peer_;
  SteadyClock::time_point start_;
};

// Finishes a unary call now with `status` (recorded by `log`) on the call's default reactor, and
// returns that reactor for the handler to return.
grpc::ServerUnaryReactor* Reply(grpc::CallbackServerContext* context, CallLog& log,
                                const grpc::Status& status, const std::string& details = {});

}  // namespace scape::server
