#include "server/stream_fit_flow.h"

#include "absl/strings/str_cat.h"
#include "server/grpc_status.h"

namespace scape::server {

using grpc::Status;
using grpc::StatusCode;

Status StreamFitFlow::NotAccepted() const {
  return Status(StatusCode::UNAVAILABLE,
                absl::StrCat("scaped is shutting down: the stream accepted ", accepted_,
                             " frames and answered them; later frames were not accepted, send "
                             "them to another server"));
}

StreamFitFlow::Actions StreamFitFlow::Next() {
  Actions a;
  if (finished_) return a;
  if (cancelled_) {
    if (pending_ == 0 && !writing_ && starting_ == 0) {
      finished_ = true;
      a.finish = Status(StatusCode::CANCELLED, "the stream was cancelled");
    }
    return a;
  }
  if (!writing_ && !outbox_.empty()) {
    write_message_ = std::move(outbox_.front());
    outbox_.pop_front();
    writing_ = true;
    a.write = true;
    ++starting_;
  }
  if (!reading_ && !read_closed_ && !error_ && !draining_ && pending_ < queue_frames_) {
    reading_ = true;
    a.read = true;
    ++starting_;
  }
  if (!writing_ && outbox_.empty() && pending_ == 0 && starting_ == 0 &&
      (error_ || read_closed_ || draining_)) {
    finished_ = true;
    a.finish = error_ ? *error_ : (read_closed_ && !rejected_) ? Status::OK : NotAccepted();
  }
  return a;
}

void StreamFitFlow::Issued(const Actions& a) { starting_ -= int(a.read) + int(a.write); }

std::optional<int64_t> StreamFitFlow::ReadDone(bool ok) {
  reading_ = false;
  if (!ok) {
    read_closed_ = true;
    return std::nullopt;
  }
  if (finished_ || cancelled_) return std::nullopt;
  if (error_ || draining_) {
    rejected_ = rejected_ || !error_;  // a frame read after the drain began: not accepted
    return std::nullopt;
  }
  ++pending_;
  return received_++;
}

bool StreamFitFlow::Drain() {
  if (finished_ || draining_) return false;
  draining_ = true;
  ++pending_;
  return true;
}

void StreamFitFlow::Fail(const Status& error) {
  if (!error_) error_ = error;
  --pending_;
}

bool StreamFitFlow::Accept(absl::Status checked, int64_t index, const std::string& field) {
  if (checked.ok() && index <= last_index_)
    checked = absl::InvalidArgumentError(absl::StrCat(
        field, ".index: ", index, " is not after the session's last frame ", last_index_));
  if (!checked.ok()) {
    Fail(ToGrpcStatus(checked));
    return false;
  }
  if (stopped()) {
    Drop();
    return false;
  }
  ++accepted_;
  last_index_ = index;
  return true;
}

void StreamFitFlow::FitDone(v1::FrameResult result) {
  --pending_;
  if (cancelled_) return;
  ++results_;
  v1::StreamFitResponse& r = outbox_.emplace_back();
  *r.mutable_result() = std::move(result);
  r.set_frames_accepted(accepted_);
  r.set_frames_pending(pending_);
}

}  // namespace scape::server
