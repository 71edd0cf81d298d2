#include "core/fit/hypothesis_evaluator.h"

#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

using Clock = std::chrono::steady_clock;
std::atomic<uint64_t> next_id{1};

double Since(Clock::time_point& t) {
  const Clock::time_point now = Clock::now();
  const double s = std::chrono::duration<double>(now - t).count();
  t = now;
  return s;
}

struct Scratch {
  uint64_t owner = 0;
  BodyMesh body;
  Vertices coarse;
  std::vector<cv::Mat> masks;
  std::vector<cv::Mat> distance;
};

}  // namespace

absl::Status HypothesisEvaluatorOptions::Validate() const {
  SCAPE_RETURN_IF_ERROR(cost.Validate());
  if (levels < 1 || levels > 4)
    return absl::InvalidArgumentError("HypothesisEvaluatorOptions.levels must be in [1, 4]");
  if (low_detail_faces < 0)
    return absl::InvalidArgumentError("HypothesisEvaluatorOptions.low_detail_faces must be >= 0");
  if (supersample != 1 && supersample != 2 && supersample != 4)
    return absl::InvalidArgumentError(absl::StrCat(
        "HypothesisEvaluatorOptions.supersample must be 1, 2 or 4, got ", supersample));
  return absl::OkStatus();
}

void EvaluationTiming::Add(const EvaluationTiming& o) {
  synthesis += o.synthesis;
  low_detail += o.low_detail;
  render += o.render;
  distance += o.distance;
  cost += o.cost;
  evaluations += o.evaluations;
}

absl::StatusOr<std::unique_ptr<HypothesisEvaluator>> HypothesisEvaluator::Create(
    std::shared_ptr<const ScapeModel> model, const CameraRig& rig,
    std::shared_ptr<SilhouetteRenderer> renderer, const HypothesisEvaluatorOptions& options) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  SCAPE_RETURN_IF_ERROR(rig.Validate());
  if (renderer == nullptr) return absl::InvalidArgumentError("HypothesisEvaluator: no renderer");
  std::unique_ptr<HypothesisEvaluator> e(new HypothesisEvaluator());
  e->options_ = options;
  e->rig_ = rig;
  e->renderer_ = std::move(renderer);
  e->id_ = next_id++;
  SynthesizerOptions so;
  so.precision = options.precision;
  SCAPE_ASSIGN_OR_RETURN(e->synthesizer_, Synthesizer::Create(model, so));
  e->edges_ = EdgesWithFaces(model->template_mesh.faces);
  if (options.low_detail_faces > 0) {
    const int faces = std::min(options.low_detail_faces, model->NumFaces());
    SCAPE_ASSIGN_OR_RETURN(e->low_detail_, MakeLevelOfDetail(model->template_mesh, faces));
  }
  return e;
}

absl::Status HypothesisEvaluator::SetObservations(const std::vector<cv::Mat>& masks) {
  if (static_cast<int>(masks.size()) != rig_.NumCameras())
    return absl::InvalidArgumentError(absl::StrCat(
        "observations: ", masks.size(), " masks for a rig of ", rig_.NumCameras(), " cameras"));
  observed_views_.clear();
  for (int v = 0; v < rig_.NumCameras(); ++v) {
    const cv::Mat& m = masks[v];
    if (m.empty()) continue;
    const Camera& c = rig_.cameras[v];
    if (m.type() != CV_8UC1 || m.cols != c.width || m.rows != c.height)
      return absl::InvalidArgumentError(
          absl::StrCat("observations: camera '", c.name, "': expected a ", c.width, "x", c.height,
                       " 8-bit single-channel mask, got ", m.cols, "x", m.rows, " with ",
                       m.channels(), " channels"));
    observed_views_.push_back(v);
  }
  if (observed_views_.empty())
    return absl::InvalidArgumentError("observations: every view is missing");
  cameras_.assign(options_.levels, {});
  observed_.assign(options_.levels, {});
  outline_cameras_.clear();
  outlines_.clear();
  for (int v : observed_views_) {
    outline_cameras_.push_back(rig_.cameras[v]);
    outlines_.push_back(ObservedOutline::FromMask(masks[v]));
  }
  for (int l = 0; l < options_.levels; ++l) {
    const double scale = l == 0 ? options_.supersample : std::ldexp(1.0, -l);
    for (int v : observed_views_) {
      cameras_[l].push_back(rig_.cameras[v].Scaled(scale));
      // Level 0 enlarges the mask by the supersampling factor (each pixel a block); the others
      // shrink it, rounding sizes as Camera::Scaled does.
      cv::Mat mask = l == 0 ? masks[v] : DownsampleSilhouette(masks[v], l);
      if (mask.cols != cameras_[l].back().width || mask.rows != cameras_[l].back().height)
        cv::resize(mask, mask, cv::Size(cameras_[l].back().width, cameras_[l].back().height), 0, 0,
                   cv::INTER_NEAREST);
      observed_[l].push_back(ObservedSilhouette::FromMask(mask));
    }
  }
  return absl::OkStatus();
}

absl::Status HypothesisEvaluator::Render(const BodyParams& params, const EvaluationLevel& level,
                                         std::vector<cv::Mat>* masks,
                                         EvaluationTiming* timing) const {
  if (observed_.empty())
    return absl::FailedPreconditionError("HypothesisEvaluator: no observations");
  if (level.halvings < 0 || level.halvings >= options_.levels)
    return absl::InvalidArgumentError(
        absl::StrCat("evaluation level ", level.halvings, " outside [0, ", options_.levels, ")"));
  if (level.low_detail && !low_detail_)
    return absl::FailedPreconditionError("HypothesisEvaluator: no low-detail mesh was built");
  thread_local Scratch scratch;
  if (scratch.owner != id_) {
    scratch = Scratch();
    scratch.owner = id_;
  }
  Clock::time_point t = Clock::now();
  SCAPE_RETURN_IF_ERROR(synthesizer_->Synthesize(params, &scratch.body));
  if (timing) timing->synthesis += Since(t);
  const Vertices* vertices = &scratch.body.vertices;
  const Faces* faces = &synthesizer_->model().template_mesh.faces;
  if (level.low_detail) {
    low_detail_->Apply(scratch.body.vertices, &scratch.coarse);
    vertices = &scratch.coarse;
    faces = &low_detail_->faces;
    if (timing) timing->low_detail += Since(t);
  }
  SCAPE_RETURN_IF_ERROR(renderer_->Render(*vertices, *faces, cameras_[level.halvings], masks));
  if (timing) timing->render += Since(t);
  return absl::OkStatus();
}

absl::Status HypothesisEvaluator::RenderHypothesis(const BodyParams& params,
                                                   const EvaluationLevel& level,
                                                   std::vector<cv::Mat>* masks) const {
  SCAPE_RETURN_IF_ERROR(Render(params, level, masks, nullptr));
  if (level.halvings == 0 && options_.supersample > 1) {
    const int down = std::countr_zero(static_cast<unsigned>(options_.supersample));
    for (cv::Mat& m : *masks) m = DownsampleSilhouette(m, down);
  }
  return absl::OkStatus();
}

absl::StatusOr<double> HypothesisEvaluator::Evaluate(const BodyParams& params,
                                                     const EvaluationLevel& level,
                                                     std::vector<SilhouetteScore>* per_view,
                                                     EvaluationTiming* timing) const {
  thread_local std::vector<cv::Mat> masks, distance;
  thread_local std::vector<cv::Rect> regions;
  SCAPE_RETURN_IF_ERROR(Render(params, level, &masks, timing));
  const auto& observed = observed_[level.halvings];
  distance.resize(masks.size());
  regions.resize(masks.size());
  Clock::time_point t = Clock::now();
  for (size_t v = 0; v < masks.size(); ++v) {
    regions[v] = ScoringRegion(masks[v], observed[v]);
    HypothesisDistance(masks[v], regions[v], &distance[v]);
  }
  if (timing) timing->distance += Since(t);
  if (per_view) per_view->resize(masks.size());
  // Distances are in pixels of the level's cameras: at a supersampled level 0, 1/supersample of
  // the camera's pixel.
  const double unit = level.halvings == 0 ? options_.supersample : 1.0;
  double total = 0;
  for (size_t v = 0; v < masks.size(); ++v) {
    SilhouetteScore s =
        ScoreWithDistance(masks[v], regions[v], distance[v], observed[v], options_.cost);
    s.cost /= unit;
    total += s.cost;
    if (per_view) (*per_view)[v] = s;
  }
  if (timing) {
    timing->cost += Since(t);
    ++timing->evaluations;
  }
  return total / static_cast<double>(masks.size());
}

}  // namespace scape
