#pragma once

// Fitting a sequence of frames (seed: scape-shape-and-pose-from-images §4 and §6): each frame is
// one annealed search (FitBody) started either from the silhouettes alone (the first frame, or
// after Reset) or from the previous frame with motion noise (tracking), followed by an optional
// deterministic local refinement. One body shape is shared by the whole sequence (the person does
// not change between frames): the betas of the first `shape_frames` frames are searched and
// averaged (weighted by fit quality), or, with shape_rounds > 0, fitted to those frames at once as
// the seed's §4 suggests (FitSharedShape); later frames keep the shape fixed.
//
// This is the unit the offline tool (`scape fit`), the daemon's sessions and the benchmark share:
// one SequenceFitter per sequence; FitFrame is called from one thread at a time and spreads its
// evaluations over options' threads itself.

#include <atomic>
#include <functional>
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

struct SequenceFitOptions {
  // The search for a frame without a start (cold: 250 particles × 12 layers) and for a tracked
  // frame (120 × 6, its first half at ½ resolution since it starts near the answer). These are the
  // defaults `scape fit` and `scaped` share.
  // A cold frame's refinements (its own, its polish's and its jumps') sweep up to 3 times per
  // step, a tracked frame's once: on bench fit --quick (seed 7) 3 sweeps everywhere took cold
  // MPJPE from 19.1 to 17.6 mm and height error from 8.6 to 5.1 mm for 9% more evaluations, but
  // took tracked frames from 2.7 to 5.9 s (2,214 to 5,133 evaluations) for 0.5 mm.
  BodyFitOptions cold = [] {
    BodyFitOptions o;
    o.search.particles = 250;
    o.search.layers = 12;
    o.refine_sweeps = 3;
    return o;
  }();
  BodyFitOptions track = [] {
    BodyFitOptions o;
    o.search.particles = 120;
    o.search.layers = 6;
    o.coarse_fraction = 0.0;
    o.medium_fraction = 0.5;
    return o;
  }();
  // Frames whose searched betas make up the sequence's shape; later frames fix betas to it.
  int shape_frames = 3;
  // With shape_rounds > 0, from the second of those frames on the shape is fitted to the last
  // `shape_batch_frames` of them at once (FitSharedShape: `shape_rounds` rounds of the shape, then
  // every frame's pose), and the frame that fitted it carries it; with 0 the shape is the
  // quality-weighted mean of the frames' own betas. Off by default: on bench fit --quick (seed 7)
  // 2 rounds took the default model's tracking from MPJPE 18.4 to 18.2 mm (vertex 14.8 -> 14.3,
  // height 4.2 -> 2.9 mm) and MakeHuman's from 22.5 to 23.0 mm (vertex 15.2 -> 15.5), 1 round
  // 17.9 and 23.2 mm: within what one draw of 6 tracked frames can tell, for 1.5–2 times the
  // evaluations of each shape frame. The batch lowers the shared objective (a MakeHuman subject's
  // tracked costs 0.0023 -> 0.0020) but the error is the pose search's: started from the truth's
  // registered body and shape, tracking drifts to 12–17 mm within 3 frames.
  int shape_batch_frames = 3;
  int shape_rounds = 0;
  // With motion_prior_stddev > 0, a tracked frame's search also holds its joint angles near its
  // start's (BodyFitOptions.motion_prior_mean: the previous frame's, or their prediction) with
  // this standard deviation, radians: silhouettes barely see a forearm's or a thigh's twist, and
  // without it a track drifts there (from a MakeHuman subject's registered body, one frame moved
  // l_forearm.x by 0.11 rad away from values the start had right). The held-out walk moves each
  // DOF 0.04 rad RMS (at most 0.13) between frames. On bench fit --quick's captures with the
  // supersampled cost and 3 cold restarts, tracked frames 1–3 of both subjects from each search
  // seed's cold frame, seeds 1–4: MakeHuman MPJPE 20.25 -> 18.52 mm (vertex 13.1 -> 11.2 mm), the
  // default model 14.71 -> 13.69 mm (vertex 11.8 -> 11.6 mm); on MakeHuman subject 0 (seeds 1–3)
  // 0.05 gave 19.3 and 0.2 gave 20.0 against 20.8 mm without and 18.1 mm at 0.1. (At whole pixels
  // it had moved the default model the other way, 18.4 -> 19.2 mm, on one seed.)
  double motion_prior_stddev = 0.1;
  // A tracked frame whose previous frame was tracked too starts from PredictMotion(the frame
  // before it, the previous frame, motion_prediction), which also centres the motion prior: the
  // previous body moved on by this fraction of its last change (0: the previous body; 1: constant
  // velocity). Off by default: the held-out walk's acceleration is a quarter of its velocity (0.01
  // against 0.04 rad RMS per DOF), yet with the motion prior, and by the protocol above, 0.5 gave
  // MakeHuman 18.28 mm against 18.52 and the default model 13.70 against 13.69 mm, and 1 gave
  // MakeHuman's subject 0 18.6 against 18.1 mm: the fits' own frame-to-frame noise is in the
  // velocity it extrapolates. It is for motion faster than the prior's standard deviation.
  double motion_prediction = 0;
  // After a cold fit, a tracked search from its answer (polishing it at the tracking cost).
  bool polish_cold = true;
  // A cold frame is fitted this many times (search, polish and jumps), each with its own seeds,
  // and the lowest cost wins: the search lands in a different mode for each seed, and with the
  // supersampled cost (`evaluator`) the lower cost is the better body. On bench fit --quick's
  // captures the cost ranked every pair of one cold MakeHuman frame's answers as their MPJPE did
  // (0.00162, 0.00136, 0.00124, 0.00107 for 32.6, 28.1, 25.4, 20.4 mm), where at whole pixels it
  // misranked both pairs (0.00169 for 27.9 mm against 0.00216 for 24.5 mm), and restarts there
  // made it worse (seed 1, 2 restarts: 25.0 against 22.5 mm). With the supersampled cost, the
  // tracking (all frames) of MakeHuman's search seeds 1 and 2 went from MPJPE 24.3 and 24.0 mm
  // with one restart to 21.9 and 23.2 mm with two and 18.9 and 20.3 mm with three; seed 3 from
  // 20.8 mm with two to 21.4 with three (vertex 13.6, 18.2, 13.7 -> 11.9, 12.5, 13.4 mm); the
  // default model's seeds 1 and 2 from 17.2 and 15.7 to 16.5 and 14.6 mm with two. Each restart
  // costs a whole cold frame (MakeHuman's took 58 s at whole pixels and one restart, 146 s with
  // two, 220–263 s with three).
  int cold_restarts = 3;
  // Kinematic jumps (core/fit/kinematic_jumps.h): after each frame's search, its body (and on a
  // cold frame each polished runner-up heading branch) with the root turned back to its children
  // (cold frames only), with the arms, the legs, or both exchanged left for right, and turned
  // about the up axis by each of the heading turns (HeadingTurns), is searched again, and the
  // lowest cost wins. A tracked frame inherits its root's twist from the frame before, and
  // untwisting it there lowered single frames' costs but led the track astray: bench fit --quick
  // (seed 7) tracked 17.2 mm with it, 15.6 mm without (MakeHuman 25.9 mm either way); the wider
  // seed-11 draw, 16.4 and 16.6 mm.
  // Silhouettes hardly tell a walk's left leg forward from its right, nor a torso turned by
  // 10–15°: the limbs hold it where it is. A cold frame gives every jump a tracked search
  // (`track`): a cold answer can be far off in more than the jump. A tracked frame, which starts
  // near its answer, only refines its jumps. After a round of jumps that lowered the cost, the
  // new answer's jumps are tried again, up to `cold_jump_rounds` / `track_jump_rounds` rounds: a
  // cold answer whose root untwisted often still wants a turn or a swap. On the bench fit --quick
  // capture (clean, track) the second cold round and the tracked turns took MPJPE from 19.7 to
  // 16.0 mm and vertex error from 18.6 to 13.6 mm, for 38,000 instead of 28,000 evaluations per
  // cold frame and 2,400 instead of 1,830 per tracked frame; a second tracked round gained
  // 0.4 mm more for 3,200. A cold frame also turns its answer by π: when both heading branches
  // kept after the limb stage face the wrong way (one cold frame of bench fit --quick --seed 2,
  // whose true heading's branch had cost 0.0162 there against 0.0139 for the wrong ones), the
  // polished runner-up cannot cover it; turned and searched, that frame went from MPJPE 390 to
  // 26 mm.
  bool kinematic_jumps = true;
  std::vector<double> cold_heading_turns = {0.25, -0.25, 0.5, -0.5, std::numbers::pi};  // radians
  std::vector<double> track_heading_turns = {0.15, -0.15};                              // radians
  int cold_jump_rounds = 2;
  int track_jump_rounds = 1;
  // A jump whose refinement is still above this multiple of the answer's objective after its
  // first step size is given up (BodyFitOptions.refine_give_up_above); +inf refines every jump to
  // the end. Over 13 tracked frames the jumps that won were within 1.09 of the answer at that
  // point and the losers mostly 1.2–3 times it: 1.35 kept every winner for 28% fewer evaluations.
  double jump_give_up_ratio = 1.35;
  // A tracked frame whose mean recall or precision drops below this is fitted again cold.
  double lost_threshold = 0.5;
  // The evaluator; its cost weighs the body outside the silhouettes and the silhouettes outside
  // the body equally (a = 0.5): with the seed's a = 0.75 the search settles on bodies that are too
  // small, inside the silhouettes (recall 0.65 against 0.83, MPJPE 325 against 54 mm on the same
  // frames; see the note on issue 5).
  // Full resolution renders at twice the camera's size (supersample 2): at whole pixels the cost
  // near an answer is pixel noise (a translation scan of ±4 mm shows bumps of 2e-5, and from a
  // tracked MakeHuman fit toward its registered truth the straight line lowers the cost while
  // every single coordinate raises it), which stalls the refinement and ranks answers at random.
  // On bench fit --quick's captures (track, all frames, one restart, search seeds 1 and 2) it took
  // the default model from MPJPE 18.4 and 17.9 mm to 17.2 and 15.7 mm (vertex 14.8 and 15.1 ->
  // 13.1 and 13.4 mm) and MakeHuman's vertex error from 15.2 and 22.0 to 14.6 and 17.4 mm (MPJPE
  // 22.5 and 25.8 -> 24.3 and 24.0 mm: its cold frames land apart, which the restarts then sort);
  // tracked from a MakeHuman subject's registered body, 15.6 -> 13.7 mm. Together with the second
  // cold restart: the default model 18.2 -> 15.5 mm (vertex 14.9 -> 12.4 mm, 2 seeds), MakeHuman
  // 23.8 -> 22.0 mm (vertex 17.9 -> 15.2 mm, 3 seeds); with three restarts MakeHuman 20.2 mm
  // (vertex 12.6 mm). A tracked frame takes about 1.6 times as long (MakeHuman 3.6 s against
  // 2.3 s).
  HypothesisEvaluatorOptions evaluator = [] {
    HypothesisEvaluatorOptions o;
    o.cost.a = 0.5;
    o.supersample = 2;
    return o;
  }();
  absl::Status Validate() const;
};

// The result of one frame. Joints and measurements are in the model's names and world metres.
struct FrameFit {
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
};

class SequenceFitter {
 public:
  static absl::StatusOr<std::unique_ptr<SequenceFitter>> Create(
      std::shared_ptr<const ScapeModel> model, const CameraRig& rig,
      std::shared_ptr<SilhouetteRenderer> renderer, const SequenceFitOptions& options);

  // Fits the next frame: `masks` one per camera of the rig (CV_8UC1 of the camera's size, 255 =
  // foreground; an empty Mat is a dropped view). `control.time_budget_s` and the frame's
  // search.time_budget_s (the tighter) bound the whole frame: its search, polish, jumps and shape
  // fit share it. Errors: bad masks (naming the camera), fewer than one observed view with a
  // foreground, cancellation before any body was evaluated.
  absl::StatusOr<FrameFit> FitFrame(int frame, double timestamp_s,
                                    const std::vector<cv::Mat>& masks,
                                    const FitControl& control = {});

  // The next frame starts from this body (a given body, e.g. from a previous run) instead of the
  // previous frame's fit; its betas become the sequence's shape when it has them.
  absl::Status SetStart(const BodyParams& start);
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
  absl::StatusOr<FrameFit> MakeFrameFit(const FrameContext& ctx, double timestamp_s,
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
  LimbSymmetry limbs_;                         // for the kinematic jumps
  // Every frame's fits run on these threads unless the caller's FitControl brings a team.
  std::unique_ptr<ForkJoinTeam> team_;
  bool have_previous_ = false;
  BodyParams previous_;
  // The frame before previous_, when both were fitted in one track (for motion_prediction).
  std::optional<BodyParams> before_previous_;
  Eigen::VectorXd shape_;
  double shape_weight_ = 0;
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

// One frame's result as a JSON object (one line, for JSONL): frame, timestamp_s, betas, body_pose,
// global_orient, transl, joints {name: [x, y, z]}, measurements {name: value}, views [{camera,
// precision, recall, cost}], precision, recall, cost, evaluations, seconds, tracked, stopped.
std::string FrameFitToJson(const FrameFit& fit);
absl::StatusOr<FrameFit> FrameFitFromJson(const std::string& json);
// Only the body of such an object: betas, body_pose, global_orient and transl (other fields are
// ignored), e.g. a start body or one line of a frames.jsonl.
absl::StatusOr<BodyParams> BodyParamsFromJson(const std::string& json);

}  // namespace scape
