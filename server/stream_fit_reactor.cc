#include "server/stream_fit_reactor.h"

#include "absl/strings/str_cat.h"
#include "server/call_admission.h"
#include "server/fit_setup.h"
#include "server/fitting_service.h"
#include "server/grpc_status.h"

namespace scape::server {

using grpc::Status;
using grpc::StatusCode;

StreamFitReactor::StreamFitReactor(DaemonState* state, grpc::CallbackServerContext* context)
    : state_(state),
      context_(context),
      log_(state, "StreamFit", context),
      flow_(state->config.stream_queue_frames) {
  Status s = Admit(state_, context_, true);
  if (s.ok()) s = TakeFitSlot(state_, &slot_);
  if (!s.ok()) {
    flow_.EndNow();
    Finish(log_.Done(s));
    return;
  }
  prep_ = state_->prep_executor->NewStrand();
  {
    std::lock_guard<std::mutex> lock(state_->streams_mu);
    state_->streams.insert(this);
    registered_ = true;
  }
  Act(Locked([&] {}));
}

void StreamFitReactor::Drain() {
  std::lock_guard<std::mutex> lock(mu_);
  if (!flow_.Drain()) return;
  if (!prep_->Post([this] { Act(Locked([&] { flow_.Drop(); })); })) flow_.Drop();
}

void StreamFitReactor::OnReadDone(bool ok) {
  Act(Locked([&] {
    const std::optional<int64_t> k = flow_.ReadDone(ok);
    if (!k) return;
    auto request = std::make_shared<v1::StreamFitRequest>(std::move(read_buf_));
    read_buf_.Clear();
    if (!prep_->Post([this, request, k = *k] { Prepare(*request, k); })) flow_.Fail(ShuttingDown());
  }));
}

void StreamFitReactor::OnWriteDone(bool ok) {
  Act(Locked([&] {
    flow_.WriteDone();
    if (!ok) Cancel();
  }));
}

void StreamFitReactor::OnCancel() {
  Act(Locked([&] { Cancel(); }));
}

void StreamFitReactor::OnDone() { delete this; }

void StreamFitReactor::Cancel() {
  flow_.Cancel();
  cancel_.store(true);
}

void StreamFitReactor::Act(StreamFitFlow::Actions a) {
  if (a.read) StartRead(&read_buf_);
  if (a.write) StartWrite(flow_.write_message());
  if (a.read || a.write) {
    StreamFitFlow::Actions next = Locked([&] { flow_.Issued(a); });
    Act(std::move(next));
  }
  if (a.finish) {
    // Give back what the stream holds before the client hears the end, so that a call it makes
    // next finds the session, the slot and the gauges free.
    if (registered_) {
      std::lock_guard<std::mutex> lock(state_->streams_mu);
      state_->streams.erase(this);
    }
    if (attached_) session_->Detach();
    if (slot_) state_->slots.Release();
    context_->AddTrailingMetadata(kFramesAcceptedKey, std::to_string(flow_.accepted()));
    const std::string details =
        absl::StrCat("session=", session_ ? session_->id() : "-",
                     " frames_accepted=", flow_.accepted(), " results=", flow_.results());
    Finish(log_.Done(*a.finish, details));
  }
}

void StreamFitReactor::Prepare(const v1::StreamFitRequest& request, int64_t k) {
  std::shared_ptr<Session> session;
  {
    std::unique_lock<std::mutex> lock(mu_);
    if (flow_.stopped()) {
      flow_.Drop();
      StreamFitFlow::Actions a = flow_.Next();
      lock.unlock();
      Act(std::move(a));
      return;
    }
    session = session_;
  }
  absl::Status st;
  const std::string field = absl::StrCat("frames[", k, "]");
  if (!session) {
    st = CheckId(request.session_id(), "session_id");
    if (st.ok()) {
      auto found = state_->sessions.Find(request.session_id());
      st = found.status();
      if (st.ok()) st = (*found)->TryAttach();
      if (st.ok()) {
        session = *found;
        std::lock_guard<std::mutex> lock(mu_);
        session_ = session;
        attached_ = true;
        flow_.set_last_index(session->last_index());
      }
    }
  } else if (!request.session_id().empty() && request.session_id() != session->id()) {
    st = absl::InvalidArgumentError(absl::StrCat(field, ".session_id: \"", request.session_id(),
                                                 "\" differs from the stream's session ",
                                                 session->id()));
  }
  DecodedFrame frame;
  if (st.ok() && !request.has_frame()) st = absl::InvalidArgumentError(field + ": no frame");
  if (st.ok()) {
    auto decoded =
        DecodeFrame(request.frame(), session->rig(), field, state_->config.max_image_bytes);
    st = decoded.status();
    if (st.ok()) frame = std::move(*decoded);
  }
  StreamFitFlow::Actions a;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (flow_.Accept(st, frame.index, field)) {
      session->set_last_index(frame.index);
      auto shared = std::make_shared<DecodedFrame>(std::move(frame));
      const SteadyClock::time_point now = SteadyClock::now();
      if (!session->strand->Post([this, shared, now] { FitTask(*shared, now); }))
        flow_.Fail(ShuttingDown());
    }
    a = flow_.Next();
  }
  Act(std::move(a));
}

void StreamFitReactor::FitTask(const DecodedFrame& frame, SteadyClock::time_point accepted_at) {
  bool skip;
  {
    std::lock_guard<std::mutex> lock(mu_);
    skip = flow_.cancelled();
  }
  v1::FrameResult result;
  if (!skip) {
    FitControl control;
    control.cancel = &cancel_;
    control.frame = frame.index;
    control.time_budget_s = DeadlineBudget(context_);
    result = session_->Fit(frame, control, SecondsSince(accepted_at), "StreamFit");
  }
  Act(Locked([&] { flow_.FitDone(std::move(result)); }));
}

}  // namespace scape::server
