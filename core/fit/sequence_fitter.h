#pragma once

// Fitting a sequence of frames (seed: scape-shape-and-pose-from-images §4 and §6): each frame is
// fitted by FitBody's annealed search and local refinement, started either from the silhouettes
// alone (the first frame, after Reset, or when the track is lost: cold, with restarts, a polish
// and kinematic jumps) or from the previous frame (tracking, with its own jumps). One body shape is
// shared by the whole sequence (the person does not change between frames): the betas of the
// first `shape_frames` frames are searched and averaged (weighted by fit quality), or, with
// shape_rounds > 0, fitted to those frames at once as the seed's §4 suggests (FitSharedShape);
// later frames keep the shape fixed.
//
// This is the unit the offline tool (`scape fit`), the daemon's sessions and the benchmark share:
// one SequenceFitter per sequence; FitFrame is called from one thread at a time and spreads its
// evaluations over options' threads itself.

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "core/body/scape_model.h"
#include "core/fit/body_fitter.h"
#include "core/camera/camera.h"
#include "core/fit/hypothesis_evaluator.h"
#include "core/fit/kinematic_jumps.h"
#include "core/raster/silhouette_renderer.h"
#include "core/geometry/mesh.h"

namespace scape {

// How a sequence is fitted; the defaults `scape fit` and `scaped` share, chosen on the captures of
// `scape bench fit --quick`.
struct SequenceFitOptions {
  // The search of a frame without a start (cold): a short annealed search (24 particles × 4
  // layers) whose answer the fit on the outlines (24 iterations) carries the rest of the way; no
  // pattern search. Its polish and its jumps are fitted on the outlines as tracked frames are.
  BodyFitOptions cold = [] {
    BodyFitOptions o;
    o.search.particles = 24;
    o.search.layers = 4;
    o.refine_sweeps = 0;
    o.contour.iterations = 24;
    return o;
  }();
  // A tracked frame: no particle search (refine_only), the fit on the outlines (12 iterations)
  // from its start, no pattern search. With refine_only off (`--track-layers N`), an annealed
  // search of 120 particles × 6 layers comes first, the first half at ½ resolution and none at ¼
  // since it starts near the answer.
  BodyFitOptions track = [] {
    BodyFitOptions o;
    o.search.particles = 120;
    o.search.layers = 6;
    o.coarse_fraction = 0.0;
    o.medium_fraction = 0.5;
    o.refine_only = true;
    o.refine_sweeps = 0;
    o.contour.iterations = 12;
    return o;
  }();
  // Measurements of the person known in advance, by control name, which cold.shape_constraint and
  // track.shape_constraint keep (set both with SetKnownMeasurements); empty: none.
  std::map<std::string, double> known_measurements;
  // Frames whose searched betas make up the sequence's shape, >= 1; later frames fix betas to it.
  int shape_frames = 3;
  // With shape_rounds > 0 (in [0, 8]), from the second shape frame on the shape is fitted to the
  // last `shape_batch_frames` (in [1, 16]) of them at once (FitSharedShape: `shape_rounds` rounds
  // of the shape, then every frame's pose; seed §4's batch remark), and the frame that fitted it
  // carries it; with 0 the shape is the quality-weighted (precision × recall) mean of the shape
  // frames' own betas.
  int shape_batch_frames = 3;
  int shape_rounds = 0;
  // With motion_prior_stddev > 0 (radians, >= 0), a tracked frame's search also holds its joint
  // angles near its start's (BodyFitOptions.motion_prior_mean: the previous frame's, or their
  // prediction) with this standard deviation: silhouettes barely see a forearm's or a thigh's
  // twist, and without it a track drifts there. 0: no motion prior.
  double motion_prior_stddev = 0.1;
  // A tracked frame whose previous frame was tracked too starts from PredictMotion(the frame
  // before it, the previous frame, motion_prediction), which also centres the motion prior: the
  // previous body moved on by this fraction of its last change, in [0, 1] (0: the previous body;
  // 1: constant velocity). For motion faster than the motion prior's standard deviation; a track
  // that lags behind a swinging arm loses it into the torso's silhouette.
  double motion_prediction = 1;
  // After a cold search, a tracked search from its answer and from each other surviving heading
  // branch (polishing them at the tracking cost); the best polished one wins.
  bool polish_cold = true;
  // A cold frame is fitted this many times, in [1, 16] (search, polish and jumps), restart k with
  // every search's seed moved by k · 1000003, and the lowest cost wins: the search lands in a
  // different mode for each seed, and with the supersampled cost (`evaluator`) the lower cost is
  // the better body.
  int cold_restarts = 3;
  // Kinematic jumps (core/fit/kinematic_jumps.h): after each frame's search, its body (and on a
  // cold frame each polished runner-up heading branch) with the root turned back to its children
  // (cold frames only: a tracked frame inherits its root's twist from the frame before), with the
  // arms, the legs, or both exchanged left for right, and turned about the up axis by each of the
  // heading turns (HeadingTurns), is searched again, and the lowest cost wins. Silhouettes hardly
  // tell a walk's left leg forward from its right, nor a torso turned by 10–15°, nor (when both
  // heading branches kept after the limb stage face the wrong way) a body from its back: hence
  // the swaps, the small turns and a cold frame's turn by π. A cold frame gives every jump a
  // tracked search (`track`), since a cold answer can be far off in more than the jump; a tracked
  // frame, which starts near its answer, only refines its jumps. After a round of jumps that
  // lowered the cost, the new answer's jumps are tried again, up to `cold_jump_rounds` /
  // `track_jump_rounds` rounds (>= 1). Turns are radians in [−π, π].
  bool kinematic_jumps = true;
  std::vector<double> cold_heading_turns = {0.25, -0.25, 0.5, -0.5, std::numbers::pi};  // radians
  std::vector<double> track_heading_turns = {0.15, -0.15};                              // radians
  int cold_jump_rounds = 2;
  int track_jump_rounds = 1;
  // A jump whose refinement is still above this multiple (>= 1) of the answer's objective after
  // its first step size is given up (BodyFitOptions.refine_give_up_above); +inf refines every
  // jump to the end.
  double jump_give_up_ratio = 1.35;
  // A tracked frame whose mean recall or precision drops below this, in [0, 1), is fitted again
  // cold, and the cheaper answer kept.
  double lost_threshold = 0.5;
  // The evaluator. Its cost weighs the body outside the silhouettes and the silhouettes outside
  // the body equally (cost.a = 0.5, where the seed's Eq. 5 takes a > 0.5: larger a settles on
  // bodies too small, inside the silhouettes). Full resolution renders at twice the camera's size
  // (supersample 2): at whole pixels the cost near an answer is pixel noise, which stalls the
  // refinement and ranks answers at random.
  HypothesisEvaluatorOptions evaluator = [] {
    HypothesisEvaluatorOptions o;
    o.cost.a = 0.5;
    o.supersample = 2;
    return o;
  }();
  // InvalidArgument naming the first field out of its range.
  absl::Status Validate() const;
};

// The result of one frame. Joints and measurements are in the model's names and world metres.
struct FrameFitResult {
  int frame = 0;
  double timestamp_s = 0;
  BodyParams params;
  std::vector<std::pair<std::string, Eigen::Vector3d>> joints;
  std::vector<std::pair<std::string, double>> measurements;  // of the sequence's shape
  std::vector<std::string> views;                            // observed cameras, rig order
  std::vector<SilhouetteScore> per_view;                     // one per entry of `views`
  double cost = 0;
  double precision = 0, recall = 0;  // means over the observed views
  int64_t evaluations = 0;
  double seconds = 0;
  bool tracked = false;  // started from the previous frame
  bool stopped = false;  // cancelled or out of time: the best body so far
  // The sequence's shape after this frame (betas): the running estimate during the shape frames,
  // then the settled shape later frames hold.
  Eigen::VectorXd shape;
};

// What a sequence has established after some frames, for another fitter to carry it on from its
// last body (SetStart).
struct SequenceProgress {
  // The body of the frame before the last one, when the last was tracked from it
  // (FrameFitResult.tracked): the next start is PredictMotion of the two, as on an unbroken track.
  std::optional<BodyParams> before;
  // The sequence's shape (the last FrameFitResult.shape; empty: the start's betas) and the frames
  // fitted, >= 0. Once they reach shape_frames the shape is settled and held; before that it goes
  // on as a running mean (each earlier frame weighing 1: the weights are not carried).
  Eigen::VectorXd shape;
  int frames_fitted = 0;
};

// The fitter of one sequence: its model, rig, evaluator and threads, and what the sequence has
// established so far (the previous frame, the shape, their measurements).
class SequenceFitter {
 public:
  // Errors: no model or renderer, invalid options, a rig the evaluator refuses.
  static absl::StatusOr<std::unique_ptr<SequenceFitter>> Create(
      std::shared_ptr<const ScapeModel> model, const CameraRig& rig,
      std::shared_ptr<SilhouetteRenderer> renderer, const SequenceFitOptions& options);

  // Fits the next frame: `masks` one per camera of the rig (CV_8UC1 of the camera's size, 255 =
  // foreground; an empty Mat is a dropped view). `control.time_budget_s` and the frame's
  // search.time_budget_s (the tighter) bound the whole frame: its search, polish, jumps and shape
  // fit share it; `control.progress` hears the evaluations of the whole frame so far. Errors: bad
  // masks (naming the camera), fewer than one observed view with a foreground, cancellation
  // before any body was evaluated.
  absl::StatusOr<FrameFitResult> FitFrame(int frame, double timestamp_s,
                                          const std::vector<cv::Mat>& masks,
                                          const FitControl& control = {});

  // The next frame starts from this body (a given body, e.g. from a previous run) instead of the
  // previous frame's fit; its betas become the sequence's shape when it has them. A sequence
  // carried on from another fitter also gives what it had established (`progress`), and its next
  // frame is then fitted as that fitter would have fitted it.
  absl::Status SetStart(const BodyParams& start, const SequenceProgress* progress = nullptr);
  // Holds `shape` (betas, at most the model's) as the sequence's settled shape from the next frame
  // on, a cold one included (its polish and jumps keep it; its search is drawn to it): for a take
  // split into chunks fitted apart from one shared shape.
  absl::Status HoldShape(const Eigen::VectorXd& shape);
  // Forgets the previous frame and the shape: the next frame is fitted cold.
  void Reset();
  // The body the next frame's search starts from: the previous frame's (or SetStart's), moved on
  // by PredictMotion when the frame before it was tracked too; empty when it is fitted cold. Its
  // betas are the previous body's (a frame after the shape frames holds the sequence's shape).
  std::optional<BodyParams> NextStart() const;

  // The synthesized body (world, metres, the template's faces).
  absl::StatusOr<TriMesh> SynthesizeMesh(const BodyParams& params) const;
  // Full-resolution silhouettes of a body in every camera of the rig (CV_8UC1, 255 = body).
  absl::StatusOr<std::vector<cv::Mat>> RenderSilhouettes(const BodyParams& params) const;

  const CameraRig& rig() const { return rig_; }
  const ScapeModel& model() const { return *model_; }
  const SequenceFitOptions& options() const { return options_; }
  // The sequence's shape so far (empty before the first frame).
  const Eigen::VectorXd& shape() const { return shape_; }
  int frames_fitted() const { return frames_fitted_; }

 private:
  struct FrameContext;

  SequenceFitter() = default;

  // The stages of FitFrame, in the order it runs them. A cold frame: `cold_restarts` times a search
  // from the silhouettes' centre and its polish (SearchCold), then its jumps; the lowest cost wins.
  absl::StatusOr<BodyFitResult> FitColdFrame(const FrameContext& ctx);
  // One cold search (seeds moved by `restart`), then a tracked search from its answer and from
  // each other surviving heading branch; the best polished one wins and the others go to
  // `runners_up`.
  absl::StatusOr<BodyFitResult> SearchCold(const FrameContext& ctx, const Eigen::Vector3d& centre,
                                           int restart, std::vector<BodyParams>* runners_up);
  // A tracked frame: a search from NextStart, fitted cold again when the track is lost, then its
  // jumps.
  absl::StatusOr<BodyFitResult> FitTrackedFrame(FrameContext& ctx);
  // When the tracked answer's mean precision or recall is under lost_threshold: a cold search,
  // kept (and the frame no longer tracked) when it costs less.
  absl::Status RecoverLostTrack(FrameContext& ctx, BodyFitResult* fit);
  // The kinematic jumps of the answer and of a cold frame's polished runners-up, each searched
  // like a tracked frame (a tracked frame's only refined), in rounds while they lower the cost; the
  // lowest cost wins.
  absl::StatusOr<BodyFitResult> TryJumps(const FrameContext& ctx, BodyFitResult fit,
                                         const std::vector<BodyParams>& runners_up, int restart);
  // The sequence's shape from this frame's answer, until it settles: FitBatchShape, or a
  // quality-weighted running mean of the frames' betas.
  absl::Status UpdateShape(const FrameContext& ctx, BodyFitResult* fit);
  // The shape fitted to the kept shape frames at once (FitSharedShape); this frame's answer takes
  // its body from the batch.
  absl::Status FitBatchShape(const FrameContext& ctx, BodyFitResult* fit);
  // The frame's result: the answer, its joints and the measurements of the sequence's shape.
  absl::StatusOr<FrameFitResult> MakeFrameFit(const FrameContext& ctx, double timestamp_s,
                                              const BodyFitResult& fit);
  // The measurements of `shape`, measured again only when it changed.
  const std::vector<std::pair<std::string, double>>& MeasurementsOf(int frame,
                                                                    const Eigen::VectorXd& shape);

  std::shared_ptr<const ScapeModel> model_;
  CameraRig rig_;
  std::shared_ptr<SilhouetteRenderer> renderer_;
  SequenceFitOptions options_;
  std::unique_ptr<HypothesisEvaluator> evaluator_;
  std::unique_ptr<Synthesizer> synthesizer_;  // for meshes and measurements
  SkeletonAnatomy anatomy_;                   // the model's, by the human naming
  LimbSymmetry limbs_;                        // for the kinematic jumps
  // Every frame's fits run on these threads unless the caller's FitControl brings a team.
  std::unique_ptr<ForkJoinTeam> team_;
  bool have_previous_ = false;
  BodyParams previous_;
  // The frame before previous_, when both were fitted in one track (for motion_prediction).
  std::optional<BodyParams> before_previous_;
  Eigen::VectorXd shape_;
  double shape_weight_ = 0;
  bool shape_held_ = false;  // HoldShape: settled whatever the frames fitted
  // The frames the shape is fitted to at once: each one's observations and body (its latest).
  std::vector<std::unique_ptr<HypothesisEvaluator>> shape_evaluators_;
  std::vector<BodyParams> shape_bodies_;
  size_t shape_next_ = 0;  // the slot the next kept frame takes (a ring)
  int frames_fitted_ = 0;
  bool have_measurements_ = false;
  Eigen::VectorXd measured_shape_;
  std::vector<std::pair<std::string, double>> measurements_;
};

// A tracked frame's prediction: `previous` with its position, its root's rotation and its joint
// angles moved on by `fraction` of their change since `before` (the root turned by that fraction
// of its turn, in world axes), the angles kept inside their limits; the betas are previous's.
BodyParams PredictMotion(const Skeleton& skeleton, const BodyParams& before,
                         const BodyParams& previous, double fraction);

// Measurements of the person known in advance (by control name, core/measure/shape_controls.h:
// height in metres, weight in kg, …) kept by every frame's fit: the cold and the tracked fits'
// shape_constraint over min(cold.betas, K) betas, which the tracked fit must search alike. An empty
// map clears them. InvalidArgument names an unknown control or a bad value; FailedPrecondition when
// the model has no controls.
absl::Status SetKnownMeasurements(const ScapeModel& model,
                                  const std::map<std::string, double>& known,
                                  SequenceFitOptions* options);

}  // namespace scape
