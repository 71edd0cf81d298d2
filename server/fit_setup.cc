#include "server/fit_setup.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <string>

#include "absl/strings/str_cat.h"
#include "core/util/status_macros.h"
#include "proto/service_convert.h"

namespace scape::server {

absl::StatusOr<FitSetup> ParseFitSetup(const DaemonState* state, bool has_rig, const v1::Rig& rig,
                                       const v1::FitOptions& options, const v1::BodyParams& start) {
  FitSetup out;
  if (!has_rig) return absl::InvalidArgumentError("rig: missing");
  auto r = RigFromProto(rig, "rig", state->config.max_cameras, state->config.max_image_side);
  if (!r.ok()) return r.status();
  out.rig = std::move(*r);
  SequenceFitOptions defaults = state->engine.defaults;
  auto o = FitOptionsFromProto(options, defaults, state->config.MaxFitThreads(),
                               state->engine.model->NumBetas(), "options");
  if (!o.ok()) return o.status();
  out.options = std::move(*o);
  if (options.known_measurements_size() > 0) {
    const std::map<std::string, double> known(options.known_measurements().begin(),
                                              options.known_measurements().end());
    if (absl::Status s = SetKnownMeasurements(*state->engine.model, known, &out.options); !s.ok())
      return Prefixed("options.known_measurements", s);
  }
  out.fields = ResultFields::From(options);
  if (HasBody(start)) {
    auto b = BodyParamsFromProto(start, *state->engine.model, "start");
    if (!b.ok()) return b.status();
    out.start = std::move(*b);
  }
  return out;
}

absl::Status ParseResume(const DaemonState* state, const v1::SequenceState& resume,
                         FitSetup* setup) {
  if (!setup->start && resume.shape_size() == 0)
    return absl::InvalidArgumentError(
        "resume: needs start (the last body fitted) or shape (a chunk fitted from a shared shape)");
  if (resume.frames_fitted() < 0 || resume.frames_fitted() > (int64_t{1} << 31) - 1)
    return absl::InvalidArgumentError(
        absl::StrCat("resume.frames_fitted: ", resume.frames_fitted(), ", must be in [0, 2^31)"));
  SequenceProgress progress;
  progress.frames_fitted = static_cast<int>(resume.frames_fitted());
  if (HasBody(resume.before_start())) {
    auto b =
        BodyParamsFromProto(resume.before_start(), *state->engine.model, "resume.before_start");
    if (!b.ok()) return b.status();
    progress.before = std::move(*b);
  }
  const int nb = state->engine.model->NumBetas();
  if (resume.shape_size() > nb)
    return absl::InvalidArgumentError(
        absl::StrCat("resume.shape: ", resume.shape_size(), " betas, the model has ", nb));
  progress.shape.resize(resume.shape_size());
  for (int b = 0; b < resume.shape_size(); ++b) {
    if (!std::isfinite(resume.shape(b)))
      return absl::InvalidArgumentError(absl::StrCat("resume.shape[", b, "]: not finite"));
    progress.shape[b] = resume.shape(b);
  }
  if (!setup->start) {
    // Fitted cold with the shape held: it must be a whole shape of these options.
    const int want = std::min(setup->options.cold.betas, nb);
    if (progress.shape.size() != want)
      return absl::InvalidArgumentError(absl::StrCat("resume.shape: ", progress.shape.size(),
                                                     " betas, the options' sequences have ", want));
  }
  setup->progress = std::move(progress);
  return absl::OkStatus();
}

absl::Status CheckFrameCount(const DaemonState* state, int n) {
  if (n == 0) return absl::InvalidArgumentError("frames: no frames");
  if (n > state->config.max_frames_per_request)
    return absl::InvalidArgumentError(absl::StrCat(
        "frames: ", n, " frames, at most ", state->config.max_frames_per_request, " per call"));
  return absl::OkStatus();
}

absl::StatusOr<std::vector<DecodedFrame>> DecodeFrames(
    const DaemonState* state, const google::protobuf::RepeatedPtrField<v1::Frame>& frames,
    const CameraRig& rig) {
  std::vector<DecodedFrame> out;
  out.reserve(frames.size());
  for (int i = 0; i < frames.size(); ++i) {
    const std::string field = absl::StrCat("frames[", i, "]");
    auto f = DecodeFrame(frames[i], rig, field, state->config.max_image_bytes);
    if (!f.ok()) return f.status();
    if (!out.empty() && f->index <= out.back().index)
      return absl::InvalidArgumentError(absl::StrCat(field, ".index: ", f->index,
                                                     " is not after the previous frame's index ",
                                                     out.back().index));
    out.push_back(std::move(*f));
  }
  return out;
}

double DeadlineBudget(const grpc::CallbackServerContext* context) {
  const auto deadline = context->deadline();
  if (deadline == std::chrono::system_clock::time_point::max()) return 0;
  const double left =
      std::chrono::duration<double>(deadline - std::chrono::system_clock::now()).count();
  return left > 1e6 ? 0 : std::max(left, 1e-3);
}

}  // namespace scape::server
