#include "server/fit_reactor.h"

#include "absl/strings/str_cat.h"
#include "server/call_admission.h"
#include "server/grpc_status.h"

namespace scape::server {

using grpc::Status;
using grpc::StatusCode;

FitReactor::FitReactor(DaemonState* state, grpc::CallbackServerContext* context,
                       const v1::FitRequest* request, v1::FitResponse* response)
    : state_(state),
      context_(context),
      request_(request),
      response_(response),
      log_(state, "Fit", context) {
  Status s = Admit(state_, context_, true);
  if (s.ok()) {
    auto setup = ParseFitSetup(state_, request_->has_rig(), request_->rig(), request_->options(),
                               request_->start());
    absl::Status st =
        setup.ok() ? CheckFrameCount(state_, request_->frames_size()) : setup.status();
    if (st.ok()) setup_ = std::move(*setup);
    s = ToGrpcStatus(st);
  }
  if (s.ok()) s = TakeFitSlot(state_, &slot_);
  if (s.ok() && !state_->prep_executor->NewStrand()->Post([this] { Prepare(); }))
    s = ShuttingDown();
  if (!s.ok()) Finish(log_.Done(s));
}

void FitReactor::OnCancel() { cancel_.store(true); }

void FitReactor::OnDone() {
  if (slot_) state_->slots.Release();
  delete this;
}

void FitReactor::Prepare() {
  started_at_ = SteadyClock::now();
  auto frames = DecodeFrames(state_, request_->frames(), setup_.rig);
  if (!frames.ok()) return Complete(ToGrpcStatus(frames.status()));
  frames_ = std::move(*frames);
  auto session = Session::Create(&state_->engine, NewId("f-"), "", setup_.rig, setup_.options,
                                 setup_.fields, setup_.start ? &*setup_.start : nullptr);
  if (!session.ok()) return Complete(ToGrpcStatus(session.status()));
  session_ = std::move(*session);
  strand_ = state_->fit_executor->NewStrand();
  ready_at_ = SteadyClock::now();
  if (!strand_->Post([this] { FitTask(0); })) Complete(ShuttingDown());
}

void FitReactor::FitTask(size_t i) {
  if (cancel_.load()) return Complete(Status::OK);
  FitControl control;
  control.cancel = &cancel_;
  control.frame = frames_[i].index;
  control.time_budget_s = DeadlineBudget(context_);
  *response_->add_results() = session_->Fit(frames_[i], control, SecondsSince(ready_at_), "Fit");
  frames_[i] = DecodedFrame();
  ready_at_ = SteadyClock::now();
  if (i + 1 == frames_.size()) return Complete(Status::OK);
  if (!strand_->Post([this, i] { FitTask(i + 1); })) Complete(ShuttingDown());
}

void FitReactor::Complete(Status s) {
  if (s.ok() && cancel_.load()) s = Status(StatusCode::CANCELLED, "the call was cancelled");
  if (s.ok()) {
    response_->set_seconds(SecondsSince(started_at_));
    const size_t bytes = response_->ByteSizeLong();
    if (bytes > static_cast<size_t>(state_->config.max_message_bytes))
      s = Status(StatusCode::RESOURCE_EXHAUSTED,
                 absl::StrCat("the results are ", bytes, " bytes, over max_message_bytes (",
                              state_->config.max_message_bytes,
                              "): fit fewer frames per call, use StreamFit or a job, or leave "
                              "return_vertices/return_silhouettes off"));
  }
  session_.reset();
  frames_.clear();
  if (slot_) state_->slots.Release();
  slot_ = false;
  Finish(log_.Done(s, absl::StrCat("frames=", request_->frames_size())));
}

}  // namespace scape::server
