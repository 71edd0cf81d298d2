#pragma once

// One hypothesis of the search = synthesis + rendering of every view + the silhouette cost (seed:
// scape-shape-and-pose-from-images §4–5): the unit the annealed particle search spends its time on.
// The evaluator holds the model's synthesizer, the renderer, an optional low-detail mesh that
// follows the synthesized one, the rig at each resolution level and the observed silhouettes
// (masks and Chamfer maps per level). Evaluate is const and safe to call from many threads at once
// (per-thread scratch; the renderer must allow concurrent calls, as both backends here do).

#include <memory>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/body/synthesizer.h"
#include "core/camera/camera.h"
#include "core/silhouette/silhouette.h"
#include "core/raster/silhouette_renderer.h"
#include "core/geometry/level_of_detail.h"
#include "core/geometry/mesh_ops.h"

namespace scape {

// How hypotheses are evaluated.
struct HypothesisEvaluatorOptions {
  SilhouetteCostOptions cost;                                 // the silhouette cost (Eq. 5)
  SynthesisPrecision precision = SynthesisPrecision::kFloat;  // the synthesizer's arithmetic
  int levels = 3;               // resolution levels prepared: full, ½, ¼ (1..4)
  int low_detail_faces = 4000;  // faces of the low-detail mesh; 0 builds none
  // Full resolution (level 0) renders each hypothesis at this multiple of the camera's size (1, 2
  // or 4) and scores it against the observed mask enlarged to match (each pixel a block), the cost
  // divided by the factor so that it stays on the scale of pixels of the camera. A body's cost
  // then moves in steps of a quarter pixel (at 2) instead of jumping as whole pixels cross its
  // outline, so the local refinement sees the slope a step of a few millimetres makes instead of
  // the pixel noise around it (see SequenceFitOptions.evaluator).
  int supersample = 1;
  // InvalidArgument naming the first field out of its range.
  absl::Status Validate() const;
};

// Seconds spent in each stage, summed over the evaluations that filled it.
struct EvaluationTiming {
  double synthesis = 0;
  double low_detail = 0;  // mapping the synthesized mesh onto the low-detail one
  double render = 0;
  double distance = 0;  // distance transforms of the hypotheses' silhouettes
  double cost = 0;
  int64_t evaluations = 0;
  void Add(const EvaluationTiming& o);
};

// How to evaluate: the resolution level and the mesh detail.
struct EvaluationLevel {
  // The resolution level: how many times the camera's size is halved, in [0, options.levels):
  // 0 full resolution (rendered at `supersample` times the camera's size), 1 ½, 2 ¼.
  int halvings = 0;
  bool low_detail = false;  // render the low-detail mesh
};

// Evaluates hypotheses against one frame's observed silhouettes (see the top of this file).
class HypothesisEvaluator {
 public:
  // Errors: invalid options or rig, no renderer, a model the synthesizer refuses.
  static absl::StatusOr<std::unique_ptr<HypothesisEvaluator>> Create(
      std::shared_ptr<const ScapeModel> model, const CameraRig& rig,
      std::shared_ptr<SilhouetteRenderer> renderer, const HypothesisEvaluatorOptions& options = {});

  // The observed silhouettes, one full-resolution mask per camera of the rig (CV_8UC1, the
  // camera's size); a camera without an observation (a dropped view) has an empty Mat and is left
  // out of the cost. Not thread-safe against concurrent Evaluate calls.
  absl::Status SetObservations(const std::vector<cv::Mat>& masks);

  // −log p of the hypothesis (Eq. 5 averaged over the observed views). `per_view` (may be null)
  // receives each observed view's score, `timing` (may be null) accumulates the stage times.
  absl::StatusOr<double> Evaluate(const BodyParams& params, const EvaluationLevel& level,
                                  std::vector<SilhouetteScore>* per_view = nullptr,
                                  EvaluationTiming* timing = nullptr) const;

  // The rendered silhouettes of a hypothesis at a level (for overlays), one per observed view, of
  // the level's size (at level 0 the camera's, whatever `supersample`).
  absl::Status RenderHypothesis(const BodyParams& params, const EvaluationLevel& level,
                                std::vector<cv::Mat>* masks) const;

  const Synthesizer& synthesizer() const { return *synthesizer_; }
  const LevelOfDetail* low_detail() const { return low_detail_ ? &*low_detail_ : nullptr; }
  // Cameras of the observed views at a level (at level 0, of `supersample` times the size).
  const std::vector<Camera>& Cameras(int level) const { return cameras_[level]; }
  // The observed views' cameras at their own resolution and their outlines there (the contour
  // fit's observations).
  const std::vector<Camera>& OutlineCameras() const { return outline_cameras_; }
  const std::vector<ObservedOutline>& Outlines() const { return outlines_; }
  SilhouetteRenderer* renderer() const { return renderer_.get(); }
  // The model template's edges with their faces (for the contour generator).
  const std::vector<EdgeFaces>& edges() const { return edges_; }
  int NumLevels() const { return options_.levels; }

 private:
  HypothesisEvaluator() = default;
  absl::Status Render(const BodyParams& params, const EvaluationLevel& level,
                      std::vector<cv::Mat>* masks, EvaluationTiming* timing) const;

  HypothesisEvaluatorOptions options_;
  CameraRig rig_;
  std::unique_ptr<Synthesizer> synthesizer_;
  std::shared_ptr<SilhouetteRenderer> renderer_;
  std::optional<LevelOfDetail> low_detail_;
  std::vector<EdgeFaces> edges_;
  std::vector<int> observed_views_;                        // rig indices with an observation
  std::vector<std::vector<Camera>> cameras_;               // [level][observed view]
  std::vector<std::vector<ObservedSilhouette>> observed_;  // [level][observed view]
  std::vector<Camera> outline_cameras_;                    // [observed view]
  std::vector<ObservedOutline> outlines_;                  // [observed view]
  uint64_t id_ = 0;                                        // scratch owner key
};

}  // namespace scape
