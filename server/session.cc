#include "server/session.h"

#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "proto/service_convert.h"

namespace scape::server {

std::shared_ptr<spdlog::logger> Log() {
  std::shared_ptr<spdlog::logger> logger = spdlog::get("scaped");
  return logger ? logger : spdlog::default_logger();
}

std::string NewId(const char* prefix) {
  static std::mutex mu;
  static std::mt19937_64 rng([] {
    std::random_device rd;
    return (uint64_t(rd()) << 32) ^ rd() ^ uint64_t(SteadyClock::now().time_since_epoch().count());
  }());
  std::lock_guard<std::mutex> lock(mu);
  return absl::StrFormat("%s%016x", prefix, rng());
}

absl::StatusOr<std::shared_ptr<Session>> Session::Create(const ModelEngine* engine, std::string id,
                                                         std::string label, const CameraRig& rig,
                                                         const SequenceFitOptions& options,
                                                         ResultFields fields,
                                                         const BodyParams* start,
                                                         const SequenceProgress* progress) {
  auto fitter = SequenceFitter::Create(engine->model, rig, engine->renderer, options);
  if (!fitter.ok()) return fitter.status();
  std::shared_ptr<Session> s(new Session());
  s->engine_ = engine;
  s->id_ = std::move(id);
  s->label_ = std::move(label);
  s->rig_ = rig;
  s->fitter_ = std::move(*fitter);
  if (start != nullptr) {
    if (absl::Status st = s->fitter_->SetStart(*start, progress); !st.ok()) return st;
  } else if (progress != nullptr) {
    if (absl::Status st = s->fitter_->HoldShape(progress->shape); !st.ok()) return st;
  }
  FitOptionsToProto(options, &s->options_proto_);
  s->options_proto_.set_return_vertices(fields.vertices);
  s->options_proto_.set_return_silhouettes(fields.silhouettes);
  s->options_proto_.set_return_rest_joints(fields.rest_joints);
  s->fields_ = fields;
  s->last_used_ = SteadyClock::now();
  return s;
}

v1::FrameResult Session::Fit(const DecodedFrame& frame, const FitControl& control,
                             double queue_seconds, const std::string& what) {
  v1::FrameResult r;
  const auto t0 = SteadyClock::now();
  absl::StatusOr<FrameFitResult> fit =
      fitter_->FitFrame(frame.index, frame.timestamp_s, frame.masks, control);
  const double seconds = std::chrono::duration<double>(SteadyClock::now() - t0).count();
  if (!fit.ok()) {
    r.set_index(frame.index);
    r.set_timestamp_s(frame.timestamp_s);
    r.set_fit_seconds(seconds);
    r.set_queue_seconds(queue_seconds);
    r.mutable_error()->set_code(static_cast<int>(fit.status().code()));
    r.mutable_error()->set_message(std::string(fit.status().message()));
    engine_->metrics->RecordFrame(seconds, 0, false, true);
    Log()->warn("rpc={} session={} frame={} status={} seconds={:.3f} error=\"{}\"", what, id_,
                frame.index, absl::StatusCodeToString(fit.status().code()), seconds,
                std::string(fit.status().message()));
    return r;
  }
  FrameFitToProto(*fit, &r);
  r.set_queue_seconds(queue_seconds);
  if (fields_.rest_joints) {
    BodyParams rest;
    rest.betas = fit->params.betas;
    rest.body_pose = Eigen::VectorXd::Zero(engine_->model->skeleton.NumPoseDofs());
    BodyMesh body;
    if (engine_->synthesizer->Synthesize(rest, &body).ok())
      for (int j = 0; j < body.joints.rows(); ++j) {
        v1::NamedPoint* p = r.add_rest_joints();
        p->set_name(engine_->model->skeleton.joint(j).name);
        p->set_x(body.joints(j, 0));
        p->set_y(body.joints(j, 1));
        p->set_z(body.joints(j, 2));
      }
  }
  if (fields_.vertices || fields_.silhouettes) {
    BodyMesh body;
    if (engine_->synthesizer->Synthesize(fit->params, &body).ok()) {
      if (fields_.vertices) {
        r.mutable_vertices()->Reserve(static_cast<int>(3 * body.vertices.rows()));
        for (int v = 0; v < body.vertices.rows(); ++v)
          for (int k = 0; k < 3; ++k) r.add_vertices(static_cast<float>(body.vertices(v, k)));
      }
      if (fields_.silhouettes) {
        std::vector<Camera> cameras;
        std::vector<int> which;
        for (int c = 0; c < rig_.NumCameras(); ++c)
          if (!frame.masks[c].empty()) {
            cameras.push_back(rig_.cameras[c]);
            which.push_back(c);
          }
        std::vector<cv::Mat> masks;
        if (engine_->renderer
                ->Render(body.vertices, engine_->model->template_mesh.faces, cameras, &masks)
                .ok())
          for (size_t i = 0; i < masks.size(); ++i) {
            v1::Silhouette* s = r.add_silhouettes();
            s->set_camera(cameras[i].name);
            s->set_width(cameras[i].width);
            s->set_height(cameras[i].height);
            s->set_png(EncodePng(masks[i]));
            s->set_foreground_pixels(cv::countNonZero(masks[i]));
          }
      }
    }
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (frames_fitted_.load() % kept_stride_ == 0) kept_params_.push_back(fit->params);
    if (kept_params_.size() > 2 * kMaxShapeFrames) {
      for (size_t i = 0; 2 * i < kept_params_.size(); ++i) kept_params_[i] = kept_params_[2 * i];
      kept_params_.resize((kept_params_.size() + 1) / 2);
      kept_stride_ *= 2;
    }
  }
  frames_fitted_.fetch_add(1);
  engine_->metrics->RecordFrame(fit->seconds, fit->evaluations, fit->stopped, false);
  Log()->info(
      "rpc={} session={} frame={} status=OK seconds={:.3f} queue_s={:.3f} evaluations={} "
      "precision={:.3f} recall={:.3f} tracked={} stopped={}",
      what, id_, frame.index, seconds, queue_seconds, fit->evaluations, fit->precision, fit->recall,
      fit->tracked, fit->stopped);
  return r;
}

absl::Status Session::TryAttach() {
  std::lock_guard<std::mutex> lock(mu_);
  if (attached_)
    return absl::FailedPreconditionError(absl::StrCat(
        "session_id: session ", id_, " already has a stream (one stream per session at a time)"));
  attached_ = true;
  last_used_ = SteadyClock::now();
  return absl::OkStatus();
}

void Session::Detach() {
  std::lock_guard<std::mutex> lock(mu_);
  attached_ = false;
  last_used_ = SteadyClock::now();
}

bool Session::attached() const {
  std::lock_guard<std::mutex> lock(mu_);
  return attached_;
}

int64_t Session::last_index() const {
  std::lock_guard<std::mutex> lock(mu_);
  return last_index_;
}

void Session::set_last_index(int64_t index) {
  std::lock_guard<std::mutex> lock(mu_);
  last_index_ = index;
}

void Session::Touch() {
  std::lock_guard<std::mutex> lock(mu_);
  last_used_ = SteadyClock::now();
}

double Session::IdleSeconds(SteadyClock::time_point now) const {
  std::lock_guard<std::mutex> lock(mu_);
  if (attached_) return 0;
  return std::chrono::duration<double>(now - last_used_).count();
}

absl::Status SessionManager::Reserve() {
  std::lock_guard<std::mutex> lock(mu_);
  if (static_cast<int>(sessions_.size()) + reserved_ >= max_sessions_)
    return absl::ResourceExhaustedError(
        absl::StrCat("max_sessions (", max_sessions_,
                     ") sessions are open: close one or wait for one to expire"));
  ++reserved_;
  return absl::OkStatus();
}

void SessionManager::Unreserve() {
  std::lock_guard<std::mutex> lock(mu_);
  --reserved_;
}

void SessionManager::Insert(std::shared_ptr<Session> session) {
  std::lock_guard<std::mutex> lock(mu_);
  --reserved_;
  sessions_[session->id()] = std::move(session);
}

absl::StatusOr<std::shared_ptr<Session>> SessionManager::Find(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  const auto it = sessions_.find(id);
  if (it == sessions_.end())
    return absl::NotFoundError(
        absl::StrCat("session_id: no session \"", id, "\" (closed, expired or never created)"));
  it->second->Touch();
  return it->second;
}

absl::StatusOr<std::shared_ptr<Session>> SessionManager::Close(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  const auto it = sessions_.find(id);
  if (it == sessions_.end())
    return absl::NotFoundError(
        absl::StrCat("session_id: no session \"", id, "\" (closed, expired or never created)"));
  if (it->second->attached())
    return absl::FailedPreconditionError(absl::StrCat(
        "session_id: session ", id, " has a stream; end the stream before closing the session"));
  std::shared_ptr<Session> s = std::move(it->second);
  sessions_.erase(it);
  return s;
}

std::vector<std::shared_ptr<Session>> SessionManager::RemoveIdle(SteadyClock::time_point now) {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<std::shared_ptr<Session>> out;
  for (auto it = sessions_.begin(); it != sessions_.end();) {
    if (it->second->IdleSeconds(now) > idle_timeout_s_) {
      out.push_back(std::move(it->second));
      it = sessions_.erase(it);
    } else {
      ++it;
    }
  }
  return out;
}

int SessionManager::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return static_cast<int>(sessions_.size());
}

absl::StatusOr<SequenceShape> Session::PostureInvariantShape(int frames) const {
  if (frames < 1 || frames > kMaxShapeFrames)
    return absl::InvalidArgumentError(absl::StrCat("posture_invariant_shape_frames: ", frames,
                                                   " is outside [1, ", kMaxShapeFrames, "]"));
  std::vector<BodyParams> params;
  {
    std::lock_guard<std::mutex> lock(mu_);
    params = kept_params_;
  }
  if (params.empty())
    return absl::FailedPreconditionError(
        absl::StrCat("session ", id_, " has fitted no frame: no posture-invariant shape"));
  SequenceShapeOptions o;
  o.max_frames = frames;
  return PostureInvariantSequenceShape(*engine_->synthesizer, params, o);
}

}  // namespace scape::server
