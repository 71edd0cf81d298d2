// Server model: gRPC's callback API (CallbackService and reactors), not the synchronous API.
//
// The synchronous API runs each call on a thread of gRPC's own pool for the call's whole life: a
// stream that fits frames for minutes would pin one of those threads, and fitting on them would
// make gRPC's pool the fitting pool, sized by gRPC, not by the daemon. With the callback API no
// thread belongs to a call: handlers and reactions return at once, and the work goes to the
// daemon's two strand executors (server/strand_executor.h):
//   - the preparation executor decodes and checks frames (PNG decoding, session set-up), off gRPC's
//     threads, since the gRPC guidance is that reactions never block;
//   - the fitting executor (worker_threads) runs the fits: a session's frames one at a time on its
//     strand (tracking needs the previous frame), sessions in parallel, round robin.
// Reactions only move messages and flags under a per-call mutex, and every Start*/Finish is issued
// after that mutex is released (a reaction may run on another thread as soon as it is issued).
// Back-pressure: a stream holds at most stream_queue_frames frames read but not answered; until
// one is answered it issues no read, so HTTP/2 flow control holds the client back. Admission: at
// most max_concurrent_fits streams, Fit calls and running jobs; beyond, RESOURCE_EXHAUSTED (jobs
// wait in their queue). Cancellation and deadlines set the call's cancel flag, which the search
// checks between evaluations: the fit stops within one annealing layer and frees its worker.

#include "server/fitting_service.h"

#include <chrono>
#include <deque>
#include <optional>

#include "absl/strings/str_cat.h"
#include "proto/service_convert.h"
#include "server/grpc_status.h"
#include "server/request_validation.h"

#ifndef SCAPE_VERSION
#define SCAPE_VERSION "dev"
#endif

namespace scape::server {
namespace {

using grpc::Status;
using grpc::StatusCode;

double SecondsSince(SteadyClock::time_point t) {
  return std::chrono::duration<double>(SteadyClock::now() - t).count();
}

std::string CodeName(StatusCode code) {
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(code));
}

// Seconds left before the call's deadline (0: no deadline), at least a millisecond.
double DeadlineBudget(const grpc::CallbackServerContext* context) {
  const auto deadline = context->deadline();
  if (deadline == std::chrono::system_clock::time_point::max()) return 0;
  const double left =
      std::chrono::duration<double>(deadline - std::chrono::system_clock::now()).count();
  return left > 1e6 ? 0 : std::max(left, 1e-3);
}

// The request log line and metrics of one call.
class CallLog {
 public:
  CallLog(DaemonState* d, const char* method, const grpc::CallbackServerContext* context)
      : d_(d), method_(method), peer_(context->peer()), start_(SteadyClock::now()) {}

  // Records the outcome; returns `status` for Finish.
  Status Done(const Status& status, const std::string& details = {}) {
    const double seconds = SecondsSince(start_);
    d_->metrics.RecordRequest(method_, status.error_code(), seconds);
    if (status.error_code() == StatusCode::RESOURCE_EXHAUSTED) d_->metrics.RecordRejected();
    const std::string extra = details.empty() ? "" : " " + details;
    if (status.ok())
      Log()->info("rpc={} peer={} status=OK seconds={:.3f}{}", method_, peer_, seconds, extra);
    else
      Log()->warn("rpc={} peer={} status={} seconds={:.3f}{} error=\"{}\"", method_, peer_,
                  CodeName(status.error_code()), seconds, extra, status.error_message());
    return status;
  }

 private:
  DaemonState* d_;
  const char* method_;
  std::string peer_;
  SteadyClock::time_point start_;
};

grpc::ServerUnaryReactor* Reply(grpc::CallbackServerContext* context, CallLog& log,
                                const Status& status, const std::string& details = {}) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  reactor->Finish(log.Done(status, details));
  return reactor;
}

Status Unavailable() {
  return Status(StatusCode::UNAVAILABLE,
                "scaped is shutting down: send the call to another server");
}

// The auth check and, for calls that start work, the shutdown check.
Status Admit(const DaemonState* d, const grpc::CallbackServerContext* context, bool starts_work) {
  Status s = d->CheckAuth(context);
  if (s.ok() && starts_work && d->draining.load()) return Unavailable();
  return s;
}

// Rig, options and starting body of a session, a Fit call or a job.
struct Setup {
  CameraRig rig;
  SequenceFitOptions options;
  ResultFields fields;
  std::optional<BodyParams> start;
};

absl::StatusOr<Setup> ParseSetup(const DaemonState* d, bool has_rig, const v1::Rig& rig,
                                 const v1::FitOptions& options, const v1::BodyParams& start) {
  Setup out;
  if (!has_rig) return absl::InvalidArgumentError("rig: missing");
  auto r = RigFromProto(rig, "rig", d->config.max_cameras, d->config.max_image_side);
  if (!r.ok()) return r.status();
  out.rig = std::move(*r);
  SequenceFitOptions defaults = d->engine.defaults;
  auto o = FitOptionsFromProto(options, defaults, d->config.MaxFitThreads(),
                               d->engine.model->NumBetas(), "options");
  if (!o.ok()) return o.status();
  out.options = std::move(*o);
  out.fields = ResultFields::From(options);
  if (HasBody(start)) {
    auto b = BodyParamsFromProto(start, *d->engine.model, "start");
    if (!b.ok()) return b.status();
    out.start = std::move(*b);
  }
  return out;
}

absl::Status CheckFrameCount(const DaemonState* d, int n) {
  if (n == 0) return absl::InvalidArgumentError("frames: no frames");
  if (n > d->config.max_frames_per_request)
    return absl::InvalidArgumentError(absl::StrCat("frames: ", n, " frames, at most ",
                                                   d->config.max_frames_per_request, " per call"));
  return absl::OkStatus();
}

// Decodes every frame of a Fit or job, indices strictly increasing.
absl::StatusOr<std::vector<DecodedFrame>> DecodeFrames(
    const DaemonState* d, const google::protobuf::RepeatedPtrField<v1::Frame>& frames,
    const CameraRig& rig) {
  std::vector<DecodedFrame> out;
  out.reserve(frames.size());
  for (int i = 0; i < frames.size(); ++i) {
    const std::string field = absl::StrCat("frames[", i, "]");
    auto f = DecodeFrame(frames[i], rig, field, d->config.max_image_bytes);
    if (!f.ok()) return f.status();
    if (!out.empty() && f->index <= out.back().index)
      return absl::InvalidArgumentError(absl::StrCat(field, ".index: ", f->index,
                                                     " is not after the previous frame's index ",
                                                     out.back().index));
    out.push_back(std::move(*f));
  }
  return out;
}

// ------------------------------------------------------------------------------------------------
// Fit: a private session whose frames are fitted one per task on its strand; the last task
// finishes the call.
class FitReactor final : public grpc::ServerUnaryReactor {
 public:
  FitReactor(DaemonState* d, grpc::CallbackServerContext* context, const v1::FitRequest* request,
             v1::FitResponse* response)
      : d_(d), context_(context), request_(request), response_(response), log_(d, "Fit", context) {
    Status s = Admit(d_, context_, true);
    if (s.ok()) {
      auto setup = ParseSetup(d_, request_->has_rig(), request_->rig(), request_->options(),
                              request_->start());
      absl::Status st = setup.ok() ? CheckFrameCount(d_, request_->frames_size()) : setup.status();
      if (st.ok()) setup_ = std::move(*setup);
      s = ToGrpcStatus(st);
    }
    if (s.ok()) {
      if (d_->slots.TryAcquire()) {
        slot_ = true;
      } else {
        s = Status(StatusCode::RESOURCE_EXHAUSTED,
                   absl::StrCat("max_concurrent_fits (", d_->slots.max(),
                                ") fits are running: retry later"));
      }
    }
    if (s.ok() && !d_->prep_executor->NewStrand()->Post([this] { Prepare(); })) s = Unavailable();
    if (!s.ok()) Finish(log_.Done(s));
  }

  void OnCancel() override { cancel_.store(true); }
  void OnDone() override {
    if (slot_) d_->slots.Release();
    delete this;
  }

 private:
  void Prepare() {
    auto frames = DecodeFrames(d_, request_->frames(), setup_.rig);
    if (!frames.ok()) return Complete(ToGrpcStatus(frames.status()));
    frames_ = std::move(*frames);
    auto session = Session::Create(&d_->engine, NewId("f-"), "", setup_.rig, setup_.options,
                                   setup_.fields, setup_.start ? &*setup_.start : nullptr);
    if (!session.ok()) return Complete(ToGrpcStatus(session.status()));
    session_ = std::move(*session);
    strand_ = d_->fit_executor->NewStrand();
    ready_at_ = SteadyClock::now();
    if (!strand_->Post([this] { FitTask(0); })) Complete(Unavailable());
  }

  // Fits frame i, then posts frame i + 1 (one task outstanding at a time, so a failed Post can
  // finish the call safely).
  void FitTask(size_t i) {
    if (cancel_.load()) return Complete(Status::OK);
    FitControl control;
    control.cancel = &cancel_;
    control.frame = frames_[i].index;
    control.time_budget_s = DeadlineBudget(context_);
    *response_->add_results() = session_->Fit(frames_[i], control, SecondsSince(ready_at_), "Fit");
    frames_[i] = DecodedFrame();
    ready_at_ = SteadyClock::now();
    if (i + 1 == frames_.size()) return Complete(Status::OK);
    if (!strand_->Post([this, i] { FitTask(i + 1); })) Complete(Unavailable());
  }

  void Complete(Status s) {
    if (s.ok() && cancel_.load()) s = Status(StatusCode::CANCELLED, "the call was cancelled");
    if (s.ok()) {
      response_->set_seconds(0);
      const size_t bytes = response_->ByteSizeLong();
      if (bytes > static_cast<size_t>(d_->config.max_message_bytes))
        s = Status(StatusCode::RESOURCE_EXHAUSTED,
                   absl::StrCat("the results are ", bytes, " bytes, over max_message_bytes (",
                                d_->config.max_message_bytes,
                                "): fit fewer frames per call, use StreamFit or a job, or leave "
                                "return_vertices/return_silhouettes off"));
    }
    session_.reset();
    frames_.clear();
    if (slot_) d_->slots.Release();
    slot_ = false;
    Finish(log_.Done(s, absl::StrCat("frames=", request_->frames_size())));
  }

  DaemonState* d_;
  grpc::CallbackServerContext* context_;
  const v1::FitRequest* request_;
  v1::FitResponse* response_;
  CallLog log_;
  Setup setup_;
  bool slot_ = false;
  std::atomic<bool> cancel_{false};
  std::vector<DecodedFrame> frames_;
  std::shared_ptr<Session> session_;
  std::shared_ptr<StrandExecutor::Strand> strand_;
  SteadyClock::time_point ready_at_;
};

// ------------------------------------------------------------------------------------------------
// StreamFit. State under mu_: `pending_` frames read but not answered (being checked, queued or
// fitted), `outbox_` results not yet written; at most one read and one write outstanding;
// `starting_` counts Start* calls decided but not yet issued, so that Finish never overtakes them.
class StreamFitReactor final
    : public grpc::ServerBidiReactor<v1::StreamFitRequest, v1::StreamFitResponse>,
      public Drainable {
 public:
  StreamFitReactor(DaemonState* d, grpc::CallbackServerContext* context)
      : d_(d), context_(context), log_(d, "StreamFit", context) {
    Status s = Admit(d_, context_, true);
    if (s.ok()) {
      if (d_->slots.TryAcquire()) {
        slot_ = true;
      } else {
        s = Status(StatusCode::RESOURCE_EXHAUSTED,
                   absl::StrCat("max_concurrent_fits (", d_->slots.max(),
                                ") fits are running: retry later"));
      }
    }
    if (!s.ok()) {
      finished_ = true;
      Finish(log_.Done(s));
      return;
    }
    prep_ = d_->prep_executor->NewStrand();
    {
      std::lock_guard<std::mutex> lock(d_->streams_mu);
      d_->streams.insert(this);
      registered_ = true;
    }
    Act(Locked([&] {}));
  }

  // Called with the daemon's streams_mu held: the stream's reaction to it runs on its preparation
  // strand (counted in pending_, so the stream cannot end before it).
  void Drain() override {
    std::lock_guard<std::mutex> lock(mu_);
    if (finished_ || draining_) return;
    draining_ = true;
    ++pending_;
    if (!prep_->Post([this] { Act(Locked([&] { --pending_; })); })) --pending_;
  }

  void OnReadDone(bool ok) override {
    Act(Locked([&] {
      reading_ = false;
      if (!ok) {
        read_closed_ = true;
      } else if (finished_ || cancelled_) {
      } else if (error_ || draining_) {
        rejected_ = rejected_ || !error_;  // a frame read after the drain began: not accepted
      } else {
        auto request = std::make_shared<v1::StreamFitRequest>(std::move(read_buf_));
        read_buf_.Clear();
        const int64_t k = received_++;
        ++pending_;
        if (!prep_->Post([this, request, k] { Prepare(*request, k); })) {
          --pending_;
          error_ = Unavailable();
        }
      }
    }));
  }

  void OnWriteDone(bool ok) override {
    Act(Locked([&] {
      writing_ = false;
      if (!ok) Cancel();
    }));
  }

  void OnCancel() override {
    Act(Locked([&] { Cancel(); }));
  }

  void OnDone() override { delete this; }

 private:
  struct Actions {
    bool read = false, write = false;
    std::optional<Status> finish;
  };

  // Runs `change` under mu_ and returns what to do next.
  template <typename F>
  Actions Locked(F&& change) {
    std::lock_guard<std::mutex> lock(mu_);
    change();
    return NextLocked();
  }

  void Cancel() {
    cancelled_ = true;
    cancel_.store(true);
  }

  Status NotAccepted() const {
    return Status(StatusCode::UNAVAILABLE,
                  absl::StrCat("scaped is shutting down: the stream accepted ", accepted_,
                               " frames and answered them; later frames were not accepted, send "
                               "them to another server"));
  }

  Actions NextLocked() {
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
      write_buf_ = std::move(outbox_.front());
      outbox_.pop_front();
      writing_ = true;
      a.write = true;
      ++starting_;
    }
    if (!reading_ && !read_closed_ && !error_ && !draining_ &&
        pending_ < d_->config.stream_queue_frames) {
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

  // Issues the decided operations; Finish last (after it `this` may be gone).
  void Act(Actions a) {
    if (a.read) StartRead(&read_buf_);
    if (a.write) StartWrite(&write_buf_);
    if (a.read || a.write) {
      Actions next = Locked([&] { starting_ -= int(a.read) + int(a.write); });
      Act(std::move(next));
    }
    if (a.finish) {
      // Give back what the stream holds before the client hears the end, so that a call it makes
      // next finds the session, the slot and the gauges free.
      if (registered_) {
        std::lock_guard<std::mutex> lock(d_->streams_mu);
        d_->streams.erase(this);
      }
      if (attached_) session_->Detach();
      if (slot_) d_->slots.Release();
      context_->AddTrailingMetadata(kFramesAcceptedKey, std::to_string(accepted_));
      const std::string details =
          absl::StrCat("session=", session_ ? session_->id() : "-", " frames_accepted=", accepted_,
                       " results=", results_);
      Finish(log_.Done(*a.finish, details));
    }
  }

  // On the stream's preparation strand: the session (first message) and the frame.
  void Prepare(const v1::StreamFitRequest& request, int64_t k) {
    std::shared_ptr<Session> session;
    {
      std::unique_lock<std::mutex> lock(mu_);
      if (cancelled_ || error_) {
        --pending_;
        Actions a = NextLocked();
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
        auto found = d_->sessions.Find(request.session_id());
        st = found.status();
        if (st.ok()) st = (*found)->TryAttach();
        if (st.ok()) {
          session = *found;
          std::lock_guard<std::mutex> lock(mu_);
          session_ = session;
          attached_ = true;
          last_index_ = session->last_index();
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
          DecodeFrame(request.frame(), session->rig(), field, d_->config.max_image_bytes);
      st = decoded.status();
      if (st.ok()) frame = std::move(*decoded);
    }
    Actions a;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (st.ok() && frame.index <= last_index_)
        st = absl::InvalidArgumentError(absl::StrCat(field, ".index: ", frame.index,
                                                     " is not after the session's last frame ",
                                                     last_index_));
      if (!st.ok()) {
        if (!error_) error_ = ToGrpcStatus(st);
        --pending_;
      } else if (cancelled_ || error_) {
        --pending_;
      } else {
        ++accepted_;
        last_index_ = frame.index;
        session->set_last_index(frame.index);
        auto shared = std::make_shared<DecodedFrame>(std::move(frame));
        const SteadyClock::time_point now = SteadyClock::now();
        if (!session->strand->Post([this, shared, now] { FitTask(*shared, now); })) {
          --pending_;
          error_ = Unavailable();
        }
      }
      a = NextLocked();
    }
    Act(std::move(a));
  }

  // On the session's fitting strand.
  void FitTask(const DecodedFrame& frame, SteadyClock::time_point accepted_at) {
    bool skip;
    {
      std::lock_guard<std::mutex> lock(mu_);
      skip = cancelled_;
    }
    v1::FrameResult result;
    if (!skip) {
      FitControl control;
      control.cancel = &cancel_;
      control.frame = frame.index;
      control.time_budget_s = DeadlineBudget(context_);
      result = session_->Fit(frame, control, SecondsSince(accepted_at), "StreamFit");
    }
    Act(Locked([&] {
      --pending_;
      if (skip || cancelled_) return;
      ++results_;
      v1::StreamFitResponse& r = outbox_.emplace_back();
      *r.mutable_result() = std::move(result);
      r.set_frames_accepted(accepted_);
      r.set_frames_pending(pending_);
    }));
  }

  DaemonState* d_;
  grpc::CallbackServerContext* context_;
  CallLog log_;
  bool slot_ = false, registered_ = false;
  std::shared_ptr<StrandExecutor::Strand> prep_;
  std::atomic<bool> cancel_{false};

  std::mutex mu_;
  v1::StreamFitRequest read_buf_;
  v1::StreamFitResponse write_buf_;
  std::deque<v1::StreamFitResponse> outbox_;
  bool reading_ = false, read_closed_ = false, writing_ = false, finished_ = false;
  bool draining_ = false, cancelled_ = false, attached_ = false, rejected_ = false;
  int starting_ = 0;
  int pending_ = 0;
  int64_t received_ = 0, accepted_ = 0, results_ = 0;
  int64_t last_index_ = -1;
  std::optional<Status> error_;
  std::shared_ptr<Session> session_;
};

// ------------------------------------------------------------------------------------------------
// WatchJob: its state lives under the job's mutex (see JobWatcher).
class WatchJobReactor final : public grpc::ServerWriteReactor<v1::JobUpdate>, public JobWatcher {
 public:
  WatchJobReactor(DaemonState* d, grpc::CallbackServerContext* context,
                  const v1::WatchJobRequest* request)
      : log_(d, "WatchJob", context), include_results_(request->include_results()) {
    Status s = Admit(d, context, false);
    if (s.ok()) s = ToGrpcStatus(CheckId(request->job_id(), "job_id"));
    if (s.ok()) {
      auto job = d->jobs->Find(request->job_id());
      s = ToGrpcStatus(job.status());
      if (s.ok()) job_ = *job;
    }
    if (!s.ok()) {
      Finish(log_.Done(s));
      return;
    }
    Action a;
    {
      std::lock_guard<std::mutex> lock(job_->mu);
      job_->watchers.insert(this);
      a = NextLocked();
    }
    Act(a);
  }

  Action OnJobChanged() override {
    dirty_ = true;
    return NextLocked();
  }

  void Act(Action a) override {
    if (a == Action::kWrite) StartWrite(&message_);
    if (a == Action::kFinish)
      Finish(log_.Done(status_, absl::StrCat("job=", job_->id, " updates=", updates_)));
  }

  void OnWriteDone(bool ok) override {
    Action a;
    {
      std::lock_guard<std::mutex> lock(job_->mu);
      writing_ = false;
      if (!ok) cancelled_ = true;
      a = NextLocked();
    }
    Act(a);
  }

  void OnCancel() override {
    if (!job_) return;
    Action a;
    {
      std::lock_guard<std::mutex> lock(job_->mu);
      cancelled_ = true;
      a = NextLocked();
    }
    Act(a);
  }

  void OnDone() override {
    if (job_) {
      std::lock_guard<std::mutex> lock(job_->mu);
      job_->watchers.erase(this);
    }
    delete this;
  }

 private:
  Action NextLocked() {
    if (finished_ || writing_) return Action::kNone;
    if (cancelled_ || sent_terminal_) {
      finished_ = true;
      status_ = cancelled_ ? Status(StatusCode::CANCELLED, "the watch was cancelled") : Status::OK;
      return Action::kFinish;
    }
    if (!dirty_) return Action::kNone;
    dirty_ = false;
    message_.Clear();
    job_->SnapshotLocked(message_.mutable_job(), false);
    if (include_results_)
      for (; sent_results_ < job_->results.size(); ++sent_results_)
        *message_.add_new_results() = job_->results[sent_results_];
    sent_terminal_ = job_->TerminalLocked();
    writing_ = true;
    ++updates_;
    return Action::kWrite;
  }

  CallLog log_;
  const bool include_results_;
  std::shared_ptr<Job> job_;
  // Under job_->mu:
  v1::JobUpdate message_;
  bool writing_ = false, finished_ = false, cancelled_ = false, sent_terminal_ = false;
  bool dirty_ = true;
  size_t sent_results_ = 0;
  int64_t updates_ = 0;
  Status status_;
};

}  // namespace

// ------------------------------------------------------------------------------------------------

grpc::ServerUnaryReactor* FittingService::GetModelInfo(grpc::CallbackServerContext* context,
                                                       const v1::GetModelInfoRequest* request,
                                                       v1::ModelInfo* response) {
  CallLog log(d_, "GetModelInfo", context);
  if (Status s = Admit(d_, context, false); !s.ok()) return Reply(context, log, s);
  ModelInfoToProto(*d_->engine.model, request->include_template(), response);
  response->set_model_path(d_->engine.model_path);
  response->set_renderer(d_->engine.renderer_name);
  response->set_server_version(SCAPE_VERSION);
  const ServerConfig& c = d_->config;
  v1::Limits* l = response->mutable_limits();
  l->set_max_cameras(c.max_cameras);
  l->set_max_image_side(c.max_image_side);
  l->set_max_image_bytes(c.max_image_bytes);
  l->set_max_message_bytes(c.max_message_bytes);
  l->set_max_frames_per_request(c.max_frames_per_request);
  l->set_max_fit_threads(c.MaxFitThreads());
  l->set_max_sessions(c.max_sessions);
  l->set_max_concurrent_fits(c.max_concurrent_fits);
  l->set_stream_queue_frames(c.stream_queue_frames);
  l->set_idle_session_timeout_s(c.idle_session_timeout_s);
  return Reply(context, log, Status::OK);
}

grpc::ServerUnaryReactor* FittingService::CreateSession(grpc::CallbackServerContext* context,
                                                        const v1::CreateSessionRequest* request,
                                                        v1::Session* response) {
  auto log = std::make_shared<CallLog>(d_, "CreateSession", context);
  if (Status s = Admit(d_, context, true); !s.ok()) return Reply(context, *log, s);
  auto setup =
      ParseSetup(d_, request->has_rig(), request->rig(), request->options(), request->start());
  absl::Status st = setup.status();
  if (st.ok()) st = CheckLabel(request->label(), "label");
  if (st.ok()) st = d_->sessions.Reserve();
  if (!st.ok()) return Reply(context, *log, ToGrpcStatus(st));
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  auto shared = std::make_shared<Setup>(std::move(*setup));
  DaemonState* d = d_;
  const bool posted =
      d_->prep_executor->NewStrand()->Post([d, request, response, reactor, log, shared] {
        auto session =
            Session::Create(&d->engine, NewId("s-"), request->label(), shared->rig, shared->options,
                            shared->fields, shared->start ? &*shared->start : nullptr);
        if (!session.ok()) {
          d->sessions.Unreserve();
          reactor->Finish(log->Done(ToGrpcStatus(session.status())));
          return;
        }
        std::shared_ptr<Session> s = std::move(*session);
        s->strand = d->fit_executor->NewStrand();
        d->sessions.Insert(s);
        response->set_session_id(s->id());
        *response->mutable_options() = s->options();
        response->set_idle_timeout_s(d->sessions.idle_timeout_s());
        response->set_label(s->label());
        for (const Camera& c : s->rig().cameras) response->add_cameras(c.name);
        reactor->Finish(log->Done(
            Status::OK, absl::StrCat("session=", s->id(), " cameras=", s->rig().NumCameras())));
      });
  if (!posted) {
    d_->sessions.Unreserve();
    reactor->Finish(log->Done(Unavailable()));
  }
  return reactor;
}

grpc::ServerUnaryReactor* FittingService::CloseSession(grpc::CallbackServerContext* context,
                                                       const v1::CloseSessionRequest* request,
                                                       v1::CloseSessionResponse* response) {
  CallLog log(d_, "CloseSession", context);
  if (Status s = Admit(d_, context, false); !s.ok()) return Reply(context, log, s);
  if (absl::Status st = CheckId(request->session_id(), "session_id"); !st.ok())
    return Reply(context, log, ToGrpcStatus(st));
  auto session = d_->sessions.Close(request->session_id());
  if (!session.ok()) return Reply(context, log, ToGrpcStatus(session.status()));
  response->set_frames_fitted((*session)->frames_fitted());
  return Reply(context, log, Status::OK, absl::StrCat("session=", request->session_id()));
}

grpc::ServerBidiReactor<v1::StreamFitRequest, v1::StreamFitResponse>* FittingService::StreamFit(
    grpc::CallbackServerContext* context) {
  return new StreamFitReactor(d_, context);
}

grpc::ServerUnaryReactor* FittingService::Fit(grpc::CallbackServerContext* context,
                                              const v1::FitRequest* request,
                                              v1::FitResponse* response) {
  return new FitReactor(d_, context, request, response);
}

grpc::ServerUnaryReactor* FittingService::SubmitJob(grpc::CallbackServerContext* context,
                                                    const v1::SubmitJobRequest* request,
                                                    v1::Job* response) {
  auto log = std::make_shared<CallLog>(d_, "SubmitJob", context);
  if (Status s = Admit(d_, context, true); !s.ok()) return Reply(context, *log, s);
  auto setup =
      ParseSetup(d_, request->has_rig(), request->rig(), request->options(), request->start());
  absl::Status st = setup.status();
  if (st.ok()) st = CheckLabel(request->label(), "label");
  if (st.ok()) st = CheckFrameCount(d_, request->frames_size());
  if (!st.ok()) return Reply(context, *log, ToGrpcStatus(st));
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  auto shared = std::make_shared<Setup>(std::move(*setup));
  DaemonState* d = d_;
  const bool posted =
      d_->prep_executor->NewStrand()->Post([d, request, response, reactor, log, shared] {
        auto frames = DecodeFrames(d, request->frames(), shared->rig);
        if (!frames.ok()) {
          reactor->Finish(log->Done(ToGrpcStatus(frames.status())));
          return;
        }
        auto job = std::make_shared<Job>();
        job->id = NewId("j-");
        job->label = request->label();
        job->rig = shared->rig;
        job->options = shared->options;
        job->fields = shared->fields;
        job->start = shared->start;
        job->frames_total = static_cast<int>(frames->size());
        job->frames = std::move(*frames);
        auto submitted = d->jobs->Submit(job);
        if (!submitted.ok()) {
          reactor->Finish(log->Done(ToGrpcStatus(submitted.status())));
          return;
        }
        {
          std::lock_guard<std::mutex> lock(job->mu);
          job->SnapshotLocked(response, false);
        }
        reactor->Finish(
            log->Done(Status::OK, absl::StrCat("job=", job->id, " frames=", job->frames_total)));
      });
  if (!posted) reactor->Finish(log->Done(Unavailable()));
  return reactor;
}

grpc::ServerUnaryReactor* FittingService::GetJob(grpc::CallbackServerContext* context,
                                                 const v1::GetJobRequest* request,
                                                 v1::Job* response) {
  CallLog log(d_, "GetJob", context);
  if (Status s = Admit(d_, context, false); !s.ok()) return Reply(context, log, s);
  if (absl::Status st = CheckId(request->job_id(), "job_id"); !st.ok())
    return Reply(context, log, ToGrpcStatus(st));
  auto job = d_->jobs->Find(request->job_id());
  if (!job.ok()) return Reply(context, log, ToGrpcStatus(job.status()));
  {
    std::lock_guard<std::mutex> lock((*job)->mu);
    (*job)->SnapshotLocked(response, request->include_results());
  }
  return Reply(context, log, Status::OK, absl::StrCat("job=", request->job_id()));
}

grpc::ServerWriteReactor<v1::JobUpdate>* FittingService::WatchJob(
    grpc::CallbackServerContext* context, const v1::WatchJobRequest* request) {
  return new WatchJobReactor(d_, context, request);
}

grpc::ServerUnaryReactor* FittingService::CancelJob(grpc::CallbackServerContext* context,
                                                    const v1::CancelJobRequest* request,
                                                    v1::Job* response) {
  CallLog log(d_, "CancelJob", context);
  if (Status s = Admit(d_, context, false); !s.ok()) return Reply(context, log, s);
  if (absl::Status st = CheckId(request->job_id(), "job_id"); !st.ok())
    return Reply(context, log, ToGrpcStatus(st));
  auto job = d_->jobs->Cancel(request->job_id());
  if (!job.ok()) return Reply(context, log, ToGrpcStatus(job.status()));
  *response = std::move(*job);
  return Reply(context, log, Status::OK, absl::StrCat("job=", request->job_id()));
}

grpc::ServerUnaryReactor* FittingService::ListJobs(grpc::CallbackServerContext* context,
                                                   const v1::ListJobsRequest* request,
                                                   v1::ListJobsResponse* response) {
  CallLog log(d_, "ListJobs", context);
  if (Status s = Admit(d_, context, false); !s.ok()) return Reply(context, log, s);
  if (!v1::JobState_IsValid(request->state()))
    return Reply(
        context, log,
        Status(StatusCode::INVALID_ARGUMENT,
               absl::StrCat("state: ", static_cast<int>(request->state()), " is not a JobState")));
  for (v1::Job& j : d_->jobs->List(request->state(), static_cast<int>(request->limit())))
    *response->add_jobs() = std::move(j);
  return Reply(context, log, Status::OK);
}

grpc::ServerUnaryReactor* FittingService::Render(grpc::CallbackServerContext* context,
                                                 const v1::RenderRequest* request,
                                                 v1::RenderResponse* response) {
  auto log = std::make_shared<CallLog>(d_, "Render", context);
  if (Status s = Admit(d_, context, true); !s.ok()) return Reply(context, *log, s);
  if (absl::Status st = CheckId(request->session_id(), "session_id"); !st.ok())
    return Reply(context, *log, ToGrpcStatus(st));
  auto session = d_->sessions.Find(request->session_id());
  if (!session.ok()) return Reply(context, *log, ToGrpcStatus(session.status()));
  auto body = BodyParamsFromProto(request->body(), *d_->engine.model, "body");
  if (!body.ok()) return Reply(context, *log, ToGrpcStatus(body.status()));
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  DaemonState* d = d_;
  std::shared_ptr<Session> s = *session;
  auto params = std::make_shared<BodyParams>(std::move(*body));
  const bool posted = d_->prep_executor->NewStrand()->Post([d, response, reactor, log, s, params] {
    auto masks = d->engine.RenderBody(*params, s->rig().cameras);
    if (!masks.ok()) {
      reactor->Finish(log->Done(ToGrpcStatus(masks.status())));
      return;
    }
    for (int c = 0; c < s->rig().NumCameras(); ++c) {
      const Camera& cam = s->rig().cameras[c];
      v1::Silhouette* v = response->add_views();
      v->set_camera(cam.name);
      v->set_width(cam.width);
      v->set_height(cam.height);
      v->set_png(EncodePng((*masks)[c]));
      v->set_foreground_pixels(cv::countNonZero((*masks)[c]));
    }
    reactor->Finish(log->Done(Status::OK, absl::StrCat("session=", s->id())));
  });
  if (!posted) reactor->Finish(log->Done(Unavailable()));
  return reactor;
}

grpc::ServerUnaryReactor* FittingService::GetMetrics(grpc::CallbackServerContext* context,
                                                     const v1::GetMetricsRequest* request,
                                                     v1::Metrics* response) {
  CallLog log(d_, "GetMetrics", context);
  if (Status s = Admit(d_, context, false); !s.ok()) return Reply(context, log, s);
  d_->metrics.ToProto(response);
  response->set_sessions_open(d_->sessions.size());
  {
    std::lock_guard<std::mutex> lock(d_->streams_mu);
    response->set_streams_open(static_cast<int>(d_->streams.size()));
  }
  response->set_fits_admitted(d_->slots.in_use());
  response->set_frames_running(d_->fit_executor->running());
  response->set_frames_queued(d_->fit_executor->queued());
  response->set_jobs_queued(d_->jobs->queued());
  response->set_jobs_running(d_->jobs->running());
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  reactor->Finish(Status::OK);  // not logged per call: scrapers poll it
  d_->metrics.RecordRequest("GetMetrics", 0, 0);
  return reactor;
}

}  // namespace scape::server
