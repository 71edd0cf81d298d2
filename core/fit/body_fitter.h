#pragma once

// Fitting one frame (seed: scape-shape-and-pose-from-images §4): the annealed search over
// (transl, global_orient, body_pose, betas) with the silhouette cost of HypothesisEvaluator plus a
// weak prior (joint angles ~ N(0, σ_pose²) inside their limits, betas ~ N(beta_prior_mean, σ²),
// and on a tracked frame joint angles ~ N(motion_prior_mean, σ_motion²)), coarse to fine: the
// early layers render the low-detail mesh at low resolution, the last ones the full mesh at full
// resolution. Without a starting body, the root starts at the silhouettes' centre (the
// least-squares intersection of the rays through each view's foreground centroid) and the
// heading is searched.
//
// Hierarchical mode (partitioned sampling, after Deutscher et al. and the seed's §6.4 remark):
// the coarse stage searches the root, the spine, the head and the shape with the limbs held (a
// cold start also tries it with the stride searched), the medium stage each limb chain with the
// rest held, the fine stage everything. Which joints are limbs and which DOFs make the stride is
// the skeleton's anatomy (SkeletonAnatomy), given by the caller. A deterministic local refinement
// follows: a Hooke–Jeeves pattern search on the full-detail cost (coordinate steps, then moves
// along each sweep's net step while they pay; steps halving).

#include <atomic>
#include <chrono>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/body/human_skeleton.h"
#include "core/body/skeleton.h"
#include "core/fit/annealed_search.h"
#include "core/fit/contour_fit.h"
#include "core/fit/hypothesis_evaluator.h"
#include "core/fit/parameter_layout.h"
#include "core/util/fork_join_team.h"

namespace scape {

// How one frame is fitted.
struct BodyFitOptions {
  AnnealedSearchOptions search;    // particles, layers, threads, seed, time budget
  int betas = 6;                   // shape coefficients searched (the model's first ones), >= 0
  double pose_prior_stddev = 0.6;  // radians, > 0: the weak prior on every joint angle
  // Weight of the negative log prior against the image cost, >= 0: small, since a prior as heavy
  // as the image cost of a good fit pulls the limbs off their silhouettes.
  double prior_weight = 1e-4;
  // Initial spreads, > 0, of a cold start (a started fit uses 0.3 times them, and 0.1 rad for
  // global_orient): transl in metres, the joint angles in radians, betas in units of σ.
  double position_stddev = 0.15;
  double pose_stddev = 0.3;
  double beta_stddev = 1.0;
  // Evaluation levels by layer fraction, 0 <= coarse_fraction <= medium_fraction <= 1: layers
  // before coarse_fraction·layers (the coarse stage) use the low-detail mesh at ¼ resolution,
  // those before medium_fraction·layers (the medium stage) at ½, the rest (the fine stage) the
  // full mesh at full resolution. A stage with nothing to search hands its layers to the next.
  double coarse_fraction = 0.4;
  double medium_fraction = 0.8;
  bool hierarchical = true;  // torso first, then limbs, then all (see above)
  // Heading hypotheses of a cold start: its first stage runs once per heading 2π·h/headings, in
  // hierarchical mode with limbs to search twice: with the legs held at the start pose and with
  // the stride (SkeletonAnatomy::stride_dofs) searched beside the torso, since straight legs cover
  // a striding silhouette best turned side-on. Every hypothesis then goes through the limb stage
  // (each limb searched with particles/2 · heading_branches/headings particles, at least 8 and at
  // most particles/2), and the best `heading_branches` after it go on (after the first stage in
  // plain mode). Both >= 1; chosen on `scape bench fit`'s clean and noisy rows.
  int headings = 4;
  int heading_branches = 3;
  // The local fit on the outlines (core/fit/contour_fit.h) from the search's answer, before the
  // pattern search; kept when it lowers the objective. contour.iterations = 0: none.
  ContourFitOptions contour = [] {
    ContourFitOptions c;
    c.iterations = 0;
    return c;
  }();
  // Sweeps of the local refinement over every searched parameter at each of its step sizes (>= 0;
  // 0: none). Steps start at refine_step_scale (> 0) · (1 cm, 0.05 rad, 0.1 σ) and halve 3 times.
  int refine_sweeps = 1;
  double refine_step_scale = 1.0;
  // Skip the particle search: only refine the starting body (needs a start).
  bool refine_only = false;
  // The refinement gives up after a step size whose objective (BodyFitResult.objective) is still
  // above this (not NaN): a kinematic jump that is not going to beat the answer it competes with
  // need not be refined to the end.
  double refine_give_up_above = std::numeric_limits<double>::infinity();
  // The cold start's mean joint angles (#DOF radians; empty: the rest pose), e.g. the anatomy's
  // relaxed pose.
  Eigen::VectorXd initial_pose;
  // Hold the betas at the start's (tracking with the sequence's shape); needs a start.
  bool fix_betas = false;
  // Centre of the shape prior (at least `betas` entries; empty: 0) and its standard deviation in
  // units of σ, > 0.
  Eigen::VectorXd beta_prior_mean;
  double beta_prior_stddev = 1.0;
  // Measurements known in advance (an actor's height): the searched betas stay in this affine
  // subspace of the first min(betas, K) (KnownMeasurementConstraint, core/measure/
  // shape_controls.h), of that size; empty: free.
  ShapeConstraint shape_constraint;
  // A tracked frame's dynamics p(θ_t | θ_t−1): the joint angles also ~ N(motion_prior_mean
  // (#DOF radians), motion_prior_stddev² (radians, > 0)), weighed by prior_weight like the rest of
  // the prior (empty: none).
  Eigen::VectorXd motion_prior_mean;
  double motion_prior_stddev = 0.1;
  // InvalidArgument naming the first field out of its range.
  absl::Status Validate() const;
};

// What a fit reports while it runs (from the calling thread, after each layer or sweep).
struct FitProgress {
  int frame = 0;
  std::string stage;        // "coarse", "medium", "fine", "outline", "refine"
  int layer = 0;            // layers done in this fit so far
  int layers = 0;           // layers the fit runs in all
  double best_cost = 0;     // lowest cost of the last layer (at its level)
  int64_t evaluations = 0;  // so far
};

// How a caller steers a running fit: cancellation, a time budget, progress reports, the threads.
struct FitControl {
  const std::atomic<bool>* cancel = nullptr;         // stops the fit between evaluations
  double time_budget_s = 0;                          // > 0: stop after this many seconds
  std::function<void(const FitProgress&)> progress;  // may be empty
  int frame = 0;                                     // passed through to FitProgress
  // Runs the evaluations; needs at least options.search.threads threads (null: FitBody starts its
  // own for the call). A team kept from fit to fit keeps each thread's scratch warm.
  ForkJoinTeam* team = nullptr;
};

// The result of FitBody.
struct BodyFitResult {
  BodyParams params;                      // the answer (betas: the searched ones)
  double cost = 0;                        // image cost at full detail and resolution
  std::vector<SilhouetteScore> per_view;  // observed views, full detail
  int64_t evaluations = 0;
  int64_t refine_evaluations = 0;  // of those, spent by the local refinement
  int64_t contour_evaluations = 0;  // of those, spent by the fit on the outlines (its syntheses)
  double search_cost = 0;          // full-detail objective (cost + prior) before the refinement
  double objective = 0;            // the objective at the answer: `cost` plus the prior
  // The outline fit's energy at its answer (core/fit/contour_fit.h); +inf when it did not run.
  double outline_energy = std::numeric_limits<double>::infinity();
  // A cold start's other surviving heading branches (e.g. the body turned by π, which casts
  // nearly the same silhouettes), best first, before refinement; empty otherwise.
  std::vector<BodyParams> alternatives;
  double seconds = 0;    // wall time of the fit
  bool stopped = false;  // cancelled or out of time
};

// The world point nearest (least squares) to the rays through each observed view's foreground
// centroid; `masks` are full-resolution, one per camera (empty = dropped).
absl::StatusOr<Eigen::Vector3d> SilhouetteCentre(const CameraRig& rig,
                                                 const std::vector<cv::Mat>& masks);

// InvalidArgument unless `c` is empty or a finite subspace of num_betas betas.
absl::Status CheckShapeConstraint(const ShapeConstraint& c, int num_betas);

// The seconds a fit may run: the tighter of options.search.time_budget_s and
// control.time_budget_s (0: no budget).
double TimeBudget(const BodyFitOptions& options, const FitControl& control);
// What is left of `budget` seconds counted from `since`, at least a millisecond (0: no budget).
double TimeLeft(double budget, std::chrono::steady_clock::time_point since);

// Fits one frame whose observations are already set on the evaluator. `anatomy` says which joints
// make up the limbs the hierarchical search partitions (LimbChains) and which DOFs a stride moves;
// an empty one has no limbs. `start` (may be null) is the starting body (previous frame or a given
// body); otherwise the root starts at the silhouette centre `centre` (world, metres) with a
// searched heading. `control.time_budget_s` and options.search.time_budget_s both bound the time
// when set. Errors: invalid options, option vectors or an anatomy whose sizes do not fit the
// model, a failed evaluation.
absl::StatusOr<BodyFitResult> FitBody(const HypothesisEvaluator& evaluator,
                                      const SkeletonAnatomy& anatomy, const BodyFitOptions& options,
                                      const BodyParams* start, const Eigen::Vector3d& centre,
                                      const FitControl& control = {});

// The shape several frames of one person share (the seed's §4 remark on processing "several
// frames in a batch fashion where the shape parameters are shared across frames"): alternating
// rounds of (1) a pattern search over the first options.betas betas on the frames' image costs
// and pose priors with every frame's body held, plus the shape prior N(beta_prior_mean, σ²)
// counted once for all of them (so each frame's share of it shrinks as frames are added), all
// divided by the frames; and (2) each frame's pose refined on its own with the shape held
// (refine_only, fix_betas). A frame alone cannot tell a longer thigh from a bent knee; the same
// thigh in several poses can. `evaluators` hold the frames' observations, one per body in
// `bodies`; the bodies are updated in place and share the resulting betas. The start is the
// frames' mean betas or one frame's own, whichever the batch objective prefers; no step raises
// the objective, and the rounds stop after one that does not lower it.
struct SharedShapeResult {
  Eigen::VectorXd betas;                               // the shared shape (options.betas entries)
  std::vector<double> costs;                           // each frame's image cost at full detail
  std::vector<std::vector<SilhouetteScore>> per_view;  // each frame's observed views
  double objective = 0;        // the batch objective (above) at the answer
  double start_objective = 0;  // the same at the start
  int rounds = 0;              // rounds that lowered it
  int64_t evaluations = 0;     // image evaluations, every frame's counted
  bool stopped = false;        // cancelled or out of time
};
absl::StatusOr<SharedShapeResult> FitSharedShape(
    const std::vector<const HypothesisEvaluator*>& evaluators, const BodyFitOptions& options,
    int rounds, std::vector<BodyParams>* bodies, const FitControl& control = {});

}  // namespace scape
