#pragma once

// Fitting sessions: a rig, fit options and one SequenceFitter (the tracking state), fitted with the
// daemon's ModelEngine. Session::Fit is the one place a frame is fitted, for streams, Fit calls and
// jobs alike; it runs on the session's strand of the fitting executor, so a session's frames are
// fitted one at a time, in order.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>

#include "absl/status/statusor.h"
#include "core/fit/sequence_fitter.h"
#include "core/measure/sequence_shape.h"
#include "scape/v1/fitting_service.pb.h"
#include "server/model_engine.h"
#include "server/request_validation.h"
#include "server/strand_executor.h"

namespace scape::server {

using SteadyClock = std::chrono::steady_clock;

// The logger of the daemon's library code ("scaped"; main sets its sinks and level).
std::shared_ptr<spdlog::logger> Log();

// A random id with a prefix ("s-" sessions, "j-" jobs): 16 hex digits.
std::string NewId(const char* prefix);

// What results carry besides the body (FitOptions.return_*).
struct ResultFields {
  bool vertices = false, silhouettes = false, rest_joints = false;
  // The return_* fields of a request's options.
  static ResultFields From(const v1::FitOptions& options) {
    return {options.return_vertices(), options.return_silhouettes(), options.return_rest_joints()};
  }
};

// One fitting session: a rig, the options in force and the fitter whose state tracks the body
// from frame to frame. Made by CreateSession (kept by SessionManager) or privately by a Fit call or
// a job.
class Session {
 public:
  // Builds the fitter; `start` (may be null) is the first frame's starting body; `progress` (may
  // be null) carries on a sequence fitted elsewhere (SequenceFitter::SetStart), or without a start
  // holds its shape from a cold first frame (HoldShape).
  static absl::StatusOr<std::shared_ptr<Session>> Create(
      const ModelEngine* engine, std::string id, std::string label, const CameraRig& rig,
      const SequenceFitOptions& options, ResultFields fields, const BodyParams* start,
      const SequenceProgress* progress = nullptr);

  // Fits the next frame (from the session's strand only). A failed fit is a result with `error`
  // set. `what` names the caller in the log line ("StreamFit", "Fit", "job j-…").
  v1::FrameResult Fit(const DecodedFrame& frame, const FitControl& control, double queue_seconds,
                      const std::string& what);

  // The most frames a posture-invariant shape is made from; the session keeps the bodies of at
  // most twice as many of its fitted frames, spread evenly over them.
  static constexpr int kMaxShapeFrames = 64;
  // The posture-invariant shape (core/measure/sequence_shape.h) of `frames` (1 … kMaxShapeFrames)
  // of the fitted frames, spread evenly; FailedPrecondition when none was fitted. Safe to call
  // from any thread.
  absl::StatusOr<SequenceShape> PostureInvariantShape(int frames) const;

  const std::string& id() const { return id_; }
  const std::string& label() const { return label_; }
  const CameraRig& rig() const { return rig_; }
  // The options in force (defaults filled in, return_* as asked).
  const v1::FitOptions& options() const { return options_proto_; }
  int64_t frames_fitted() const { return frames_fitted_.load(); }

  // The fitting executor's strand of this session (set by whoever runs its frames).
  std::shared_ptr<StrandExecutor::Strand> strand;

  // Streams: one at a time. TryAttach fails (FailedPrecondition) when one is attached.
  absl::Status TryAttach();
  void Detach();
  bool attached() const;
  // Index of the last frame accepted (−1 before any); frames must come after it.
  int64_t last_index() const;
  void set_last_index(int64_t index);
  // Marks a call on the session now (idle timeout).
  void Touch();
  // Seconds since the last call; 0 while a stream is attached.
  double IdleSeconds(SteadyClock::time_point now) const;

 private:
  Session() = default;

  const ModelEngine* engine_ = nullptr;
  std::string id_, label_;
  CameraRig rig_;
  v1::FitOptions options_proto_;
  ResultFields fields_;
  std::unique_ptr<SequenceFitter> fitter_;  // used from the strand only
  std::atomic<int64_t> frames_fitted_{0};
  // Every kept_stride_-th fitted frame's body (guarded by mu_): when more than
  // 2 · kMaxShapeFrames are kept, every other one goes and the stride doubles.
  std::vector<BodyParams> kept_params_;
  int64_t kept_stride_ = 1;

  mutable std::mutex mu_;
  bool attached_ = false;
  int64_t last_index_ = -1;
  SteadyClock::time_point last_used_;
};

// The sessions made by CreateSession, by id.
class SessionManager {
 public:
  // At most `max_sessions` open at once; a session idle longer than `idle_timeout_s` seconds is
  // closed by RemoveIdle.
  SessionManager(int max_sessions, double idle_timeout_s)
      : max_sessions_(max_sessions), idle_timeout_s_(idle_timeout_s) {}

  // Holds a place for a session being created: ResourceExhausted when max_sessions are open or
  // being created. Every successful Reserve is followed by Insert or Unreserve.
  absl::Status Reserve();
  // Gives back a place reserved for a session that could not be made.
  void Unreserve();
  // Adds a session made in a reserved place.
  void Insert(std::shared_ptr<Session> session);

  // NotFound naming the id; touches the session.
  absl::StatusOr<std::shared_ptr<Session>> Find(const std::string& id);
  // Removes it: NotFound, or FailedPrecondition while a stream is attached.
  absl::StatusOr<std::shared_ptr<Session>> Close(const std::string& id);
  // Removes and returns the sessions idle for longer than the timeout.
  std::vector<std::shared_ptr<Session>> RemoveIdle(SteadyClock::time_point now);

  // Sessions open now.
  int size() const;
  double idle_timeout_s() const { return idle_timeout_s_; }
  int max_sessions() const { return max_sessions_; }

 private:
  const int max_sessions_;
  const double idle_timeout_s_;
  mutable std::mutex mu_;
  std::map<std::string, std::shared_ptr<Session>> sessions_;
  int reserved_ = 0;
};

}  // namespace scape::server
