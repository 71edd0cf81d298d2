#include "core/fit/sequence_fitter.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <optional>

#include "absl/strings/str_cat.h"
#include "core/body/human_skeleton.h"
#include "core/body/rotation.h"
#include "core/measure/measurements.h"
#include "core/measure/shape_controls.h"
#include "core/util/log.h"
#include "core/util/status_macros.h"

namespace scape {

BodyParams PredictMotion(const Skeleton& skeleton, const BodyParams& before,
                         const BodyParams& previous, double fraction) {
  BodyParams out = previous;
  if (fraction == 0) return out;
  out.transl += fraction * (previous.transl - before.transl);
  // The root's turn from `before` to `previous` (world axes), taken on by the fraction.
  const Eigen::Matrix3d r = AxisAngleToMatrix(previous.global_orient);
  const Eigen::Vector3d turn =
      MatrixToAxisAngle(r * AxisAngleToMatrix(before.global_orient).transpose());
  out.global_orient = MatrixToAxisAngle(AxisAngleToMatrix(fraction * turn) * r);
  if (before.body_pose.size() == previous.body_pose.size())
    out.body_pose += fraction * (previous.body_pose - before.body_pose);
  for (int j = 0; j < skeleton.NumJoints(); ++j)
    for (size_t k = 0; k < skeleton.joint(j).dofs.size(); ++k) {
      const JointDof& dof = skeleton.joint(j).dofs[k];
      double& v = out.body_pose[skeleton.DofOffset(j) + static_cast<int>(k)];
      v = std::clamp(v, dof.min_angle, dof.max_angle);
    }
  return out;
}

absl::Status SequenceFitOptions::Validate() const {
  SCAPE_RETURN_IF_ERROR(cold.Validate());
  SCAPE_RETURN_IF_ERROR(track.Validate());
  SCAPE_RETURN_IF_ERROR(evaluator.Validate());
  if (shape_frames < 1)
    return absl::InvalidArgumentError("SequenceFitOptions.shape_frames must be >= 1");
  if (shape_batch_frames < 1 || shape_batch_frames > 16 || shape_rounds < 0 || shape_rounds > 8)
    return absl::InvalidArgumentError(
        "SequenceFitOptions: shape_batch_frames must be in [1, 16] and shape_rounds in [0, 8]");
  if (!(lost_threshold >= 0 && lost_threshold < 1))
    return absl::InvalidArgumentError("SequenceFitOptions.lost_threshold must be in [0, 1)");
  if (!(motion_prior_stddev >= 0))
    return absl::InvalidArgumentError("SequenceFitOptions.motion_prior_stddev must be >= 0");
  if (!(motion_prediction >= 0 && motion_prediction <= 1))
    return absl::InvalidArgumentError("SequenceFitOptions.motion_prediction must be in [0, 1]");
  if (!(jump_give_up_ratio >= 1))
    return absl::InvalidArgumentError("SequenceFitOptions.jump_give_up_ratio must be >= 1");
  if (cold_restarts < 1 || cold_restarts > 16)
    return absl::InvalidArgumentError(
        absl::StrCat("SequenceFitOptions.cold_restarts must be in [1, 16], got ", cold_restarts));
  if (cold_jump_rounds < 1 || track_jump_rounds < 1)
    return absl::InvalidArgumentError(
        "SequenceFitOptions.cold_jump_rounds and track_jump_rounds must be >= 1");
  for (const auto& [name, turns] : {std::pair{"cold_heading_turns", &cold_heading_turns},
                                    std::pair{"track_heading_turns", &track_heading_turns}})
    for (const double turn : *turns)
      if (!std::isfinite(turn) || std::abs(turn) > std::numbers::pi)
        return absl::InvalidArgumentError(absl::StrCat("SequenceFitOptions.", name, ": ", turn,
                                                       " is not an angle in [-π, π]"));
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<SequenceFitter>> SequenceFitter::Create(
    std::shared_ptr<const ScapeModel> model, const CameraRig& rig,
    std::shared_ptr<SilhouetteRenderer> renderer, const SequenceFitOptions& options) {
  if (model == nullptr || renderer == nullptr)
    return absl::InvalidArgumentError("SequenceFitter: a model and a renderer are needed");
  SCAPE_RETURN_IF_ERROR(options.Validate());
  std::unique_ptr<SequenceFitter> f(new SequenceFitter());
  f->model_ = model;
  f->rig_ = rig;
  f->renderer_ = renderer;
  f->options_ = options;
  SCAPE_ASSIGN_OR_RETURN(f->evaluator_,
                         HypothesisEvaluator::Create(model, rig, renderer, options.evaluator));
  SynthesizerOptions so;
  SCAPE_ASSIGN_OR_RETURN(f->synthesizer_, Synthesizer::Create(model, so));
  f->anatomy_ = HumanAnatomy(model->skeleton);
  f->limbs_ = FindLimbSymmetry(model->skeleton, f->anatomy_, model->up);
  f->team_ = std::make_unique<ForkJoinTeam>(
      std::max(options.cold.search.threads, options.track.search.threads));
  return f;
}

absl::Status SequenceFitter::SetStart(const BodyParams& start, const SequenceProgress* progress) {
  SCAPE_RETURN_IF_ERROR(model_->skeleton.CheckParams(start, model_->NumBetas()));
  if (progress != nullptr) {
    if (progress->before)
      SCAPE_RETURN_IF_ERROR(model_->skeleton.CheckParams(*progress->before, model_->NumBetas()));
    if (progress->frames_fitted < 0)
      return absl::InvalidArgumentError(
          absl::StrCat("frames fitted: ", progress->frames_fitted, ", must be >= 0"));
    if (progress->shape.size() > model_->NumBetas() || !progress->shape.allFinite())
      return absl::InvalidArgumentError(absl::StrCat("shape: ", progress->shape.size(),
                                                     " betas, at most ", model_->NumBetas(),
                                                     ", all finite"));
  }
  previous_ = start;
  have_previous_ = true;
  before_previous_ = progress != nullptr ? progress->before : std::nullopt;
  if (progress != nullptr && progress->shape.size() > 0) {
    shape_ = progress->shape;
    shape_weight_ = std::max(1, progress->frames_fitted);
  } else if (start.betas.size() > 0) {
    shape_ = start.betas;
    shape_weight_ = 1;
  }
  frames_fitted_ = progress != nullptr ? progress->frames_fitted : 0;
  return absl::OkStatus();
}

absl::Status SequenceFitter::HoldShape(const Eigen::VectorXd& shape) {
  const int nb = std::min(options_.cold.betas, model_->NumBetas());
  if (shape.size() != nb || !shape.allFinite())
    return absl::InvalidArgumentError(
        absl::StrCat("shape: ", shape.size(), " betas, the sequence's have ", nb, ", all finite"));
  shape_ = shape;
  shape_weight_ = 1;
  shape_held_ = true;
  return absl::OkStatus();
}

void SequenceFitter::Reset() {
  shape_held_ = false;
  have_previous_ = false;
  before_previous_.reset();
  shape_.resize(0);
  shape_weight_ = 0;
  shape_bodies_.clear();
  shape_next_ = 0;
  frames_fitted_ = 0;
}

std::optional<BodyParams> SequenceFitter::NextStart() const {
  if (!have_previous_) return std::nullopt;
  if (!before_previous_) return previous_;
  return PredictMotion(model_->skeleton, *before_previous_, previous_, options_.motion_prediction);
}

// What the helpers of one FitFrame call share: the frame, its masks, its control and time
// budget, whether the shape is settled, and whether the frame is (still) tracked.
struct SequenceFitter::FrameContext {
  int frame = 0;
  const std::vector<cv::Mat>* masks = nullptr;
  std::chrono::steady_clock::time_point t0;
  FitControl base;             // the caller's control with the frame and the team set
  double budget = 0;           // seconds for the whole frame (0: none)
  bool shape_settled = false;  // the search holds the sequence's shape
  bool tracked = false;        // the answer so far was started from the previous frame

  // `base` with what is left of the frame's budget: every search, polish, jump and shape fit gets
  // what is left of the one budget, not a budget of its own.
  FitControl Left() const {
    FitControl c = base;
    c.time_budget_s = TimeLeft(budget, t0);
    return c;
  }
};

namespace {

// Restart k of a cold frame searches with seeds of its own (restart 0 with the options' seeds).
BodyFitOptions Reseeded(BodyFitOptions o, int restart) {
  o.search.seed += static_cast<uint64_t>(restart) * 1000003;
  return o;
}

}  // namespace

absl::StatusOr<FrameFitResult> SequenceFitter::FitFrame(int frame, double timestamp_s,
                                                        const std::vector<cv::Mat>& masks,
                                                        const FitControl& control) {
  FrameContext ctx;
  ctx.t0 = std::chrono::steady_clock::now();
  if (static_cast<int>(masks.size()) != rig_.NumCameras())
    return absl::InvalidArgumentError(absl::StrCat("frame ", frame, ": ", masks.size(),
                                                   " masks for a rig of ", rig_.NumCameras(),
                                                   " cameras"));
  SCAPE_RETURN_IF_ERROR(evaluator_->SetObservations(masks));
  ctx.frame = frame;
  ctx.masks = &masks;
  ctx.base = control;
  ctx.base.frame = frame;
  if (control.progress) {
    // The frame's searches each count their evaluations from 0: the caller hears the frame's so
    // far (a count below the last report's is a new search's).
    auto finished = std::make_shared<int64_t>(0), last = std::make_shared<int64_t>(0);
    ctx.base.progress = [finished, last, report = control.progress](const FitProgress& p) {
      if (p.evaluations < *last) *finished += *last;
      *last = p.evaluations;
      FitProgress frame_so_far = p;
      frame_so_far.evaluations = *finished + p.evaluations;
      report(frame_so_far);
    };
  }
  if (ctx.base.team == nullptr) ctx.base.team = team_.get();
  ctx.budget = TimeBudget(have_previous_ ? options_.track : options_.cold, control);
  ctx.shape_settled = shape_.size() > 0 && (shape_held_ || frames_fitted_ >= options_.shape_frames);

  BodyFitResult fit;
  if (have_previous_) {
    SCAPE_ASSIGN_OR_RETURN(fit, FitTrackedFrame(ctx));
  } else {
    SCAPE_ASSIGN_OR_RETURN(fit, FitColdFrame(ctx));
  }
  SCAPE_RETURN_IF_ERROR(UpdateShape(ctx, &fit));
  before_previous_ = ctx.tracked ? std::optional<BodyParams>(previous_) : std::nullopt;
  previous_ = fit.params;
  have_previous_ = true;
  ++frames_fitted_;
  return MakeFrameFit(ctx, timestamp_s, fit);
}

absl::StatusOr<BodyFitResult> SequenceFitter::FitColdFrame(const FrameContext& ctx) {
  // Each restart is a whole cold fit (search, polish, jumps) with its own seeds; the lowest cost
  // wins. A restart cut short by the frame's time or a cancellation ends them, and loses unless it
  // is the first or did better.
  SCAPE_ASSIGN_OR_RETURN(const Eigen::Vector3d centre, SilhouetteCentre(rig_, *ctx.masks));
  BodyFitResult fit;
  int64_t evaluations = 0;
  for (int restart = 0; restart < options_.cold_restarts; ++restart) {
    std::vector<BodyParams> runners_up;
    SCAPE_ASSIGN_OR_RETURN(BodyFitResult f, SearchCold(ctx, centre, restart, &runners_up));
    SCAPE_ASSIGN_OR_RETURN(f, TryJumps(ctx, std::move(f), runners_up, restart));
    evaluations += f.evaluations;
    CoreLog().debug("frame {}: cold restart {} of {}: cost {:.5f}", ctx.frame, restart + 1,
                    options_.cold_restarts, f.cost);
    const bool stopped = f.stopped;
    if (restart == 0 || f.cost < fit.cost) fit = std::move(f);
    if (stopped) break;
  }
  fit.evaluations = evaluations;
  return fit;
}

absl::StatusOr<BodyFitResult> SequenceFitter::SearchCold(const FrameContext& ctx,
                                                         const Eigen::Vector3d& centre, int restart,
                                                         std::vector<BodyParams>* runners_up) {
  BodyFitOptions o = Reseeded(options_.cold, restart);
  if (o.initial_pose.size() == 0) o.initial_pose = anatomy_.relaxed_pose;
  // A settled shape draws the search (it has no start to hold it from) and is held by the polish.
  if (ctx.shape_settled && shape_.size() >= std::min(o.betas, model_->NumBetas()))
    o.beta_prior_mean = shape_;
  SCAPE_ASSIGN_OR_RETURN(BodyFitResult fit,
                         FitBody(*evaluator_, anatomy_, o, nullptr, centre, ctx.Left()));
  if (!options_.polish_cold || fit.stopped) return fit;
  // The polish: a tracked search from the answer and from each other surviving heading branch, as
  // if it were the previous frame. A polished fit is never worse than its start (FitBody keeps
  // its start when nothing better turns up), and polishing the runner-up too lets a front/back
  // flip lose on the evidence of the whole search.
  std::vector<BodyParams> starts = {fit.params};
  starts.insert(starts.end(), fit.alternatives.begin(), fit.alternatives.end());
  int64_t evaluations = fit.evaluations;
  std::optional<BodyFitResult> best;
  for (BodyParams s : starts) {
    BodyFitOptions t = Reseeded(options_.track, restart);
    t.refine_sweeps = options_.cold.refine_sweeps;
    if (ctx.shape_settled) {
      s.betas = shape_;
      t.fix_betas = true;
    } else {
      t.beta_prior_mean = s.betas;
    }
    SCAPE_ASSIGN_OR_RETURN(BodyFitResult polished, FitBody(*evaluator_, anatomy_, t, &s,
                                                           Eigen::Vector3d::Zero(), ctx.Left()));
    evaluations += polished.evaluations;
    CoreLog().debug("frame {}: a cold branch at heading {:.3f} rad polishes to {:.3f}, cost {:.5f}",
                    ctx.frame, s.global_orient[2], polished.params.global_orient[2], polished.cost);
    const bool stopped = polished.stopped;
    if (!best || polished.cost < best->cost) {
      if (best) runners_up->push_back(best->params);
      best = std::move(polished);
    } else {
      runners_up->push_back(polished.params);
    }
    if (stopped) break;
  }
  best->evaluations = evaluations;
  return std::move(*best);
}

absl::StatusOr<BodyFitResult> SequenceFitter::FitTrackedFrame(FrameContext& ctx) {
  BodyFitOptions o = options_.track;
  BodyParams start = *NextStart();
  if (options_.motion_prior_stddev > 0) {
    o.motion_prior_mean = start.body_pose;
    o.motion_prior_stddev = options_.motion_prior_stddev;
  }
  if (ctx.shape_settled) {
    start.betas = shape_;
    o.fix_betas = true;
  } else if (shape_.size() > 0) {
    o.beta_prior_mean = shape_;
  }
  SCAPE_ASSIGN_OR_RETURN(BodyFitResult fit, FitBody(*evaluator_, anatomy_, o, &start,
                                                    Eigen::Vector3d::Zero(), ctx.Left()));
  ctx.tracked = true;
  SCAPE_RETURN_IF_ERROR(RecoverLostTrack(ctx, &fit));
  return TryJumps(ctx, std::move(fit), {}, 0);
}

absl::Status SequenceFitter::RecoverLostTrack(FrameContext& ctx, BodyFitResult* fit) {
  const double p = MeanOf(fit->per_view, &SilhouetteScore::precision);
  const double r = MeanOf(fit->per_view, &SilhouetteScore::recall);
  if (fit->stopped || !(std::min(p, r) < options_.lost_threshold)) return absl::OkStatus();
  // Lost: fit again from the silhouettes alone and keep the better.
  CoreLog().info("frame {}: track lost (precision {:.2f}, recall {:.2f}), fitting cold", ctx.frame,
                 p, r);
  auto centre = SilhouetteCentre(rig_, *ctx.masks);
  if (!centre.ok()) return absl::OkStatus();
  BodyFitOptions c = options_.cold;
  if (c.initial_pose.size() == 0) c.initial_pose = anatomy_.relaxed_pose;
  if (shape_.size() > 0) c.beta_prior_mean = shape_;
  SCAPE_ASSIGN_OR_RETURN(BodyFitResult cold,
                         FitBody(*evaluator_, anatomy_, c, nullptr, *centre, ctx.Left()));
  cold.evaluations += fit->evaluations;
  if (cold.cost < fit->cost) {
    *fit = std::move(cold);
    ctx.tracked = false;
  } else {
    fit->evaluations = cold.evaluations;
  }
  return absl::OkStatus();
}

absl::StatusOr<BodyFitResult> SequenceFitter::TryJumps(const FrameContext& ctx, BodyFitResult fit,
                                                       const std::vector<BodyParams>& runners_up,
                                                       int restart) {
  if (!options_.kinematic_jumps || fit.stopped) return fit;
  // Each jump is searched like a tracked frame. A cold frame's jumps fit the shape as its search
  // did (held once the sequence's shape settled); a tracked frame only refines its jumps (its
  // steps carry a jump into its new mode) and holds the shape its own search fitted, since a jump
  // changes the pose.
  const bool tracked = ctx.tracked;
  BodyFitOptions t = Reseeded(options_.track, restart);
  t.refine_only = tracked || options_.track.refine_only;
  // Every jump gets a local fit: the outlines' when the options have it, else at least a sweep.
  t.refine_sweeps = (tracked ? options_.track : options_.cold).refine_sweeps;
  if (t.refine_sweeps < 1 && t.contour.iterations <= 0) t.refine_sweeps = 1;
  if (ctx.shape_settled || tracked) {
    t.fix_betas = true;
  } else {
    t.beta_prior_mean = shape_.size() > 0 ? shape_ : fit.params.betas;
  }
  int64_t evaluations = fit.evaluations;
  bool stopped = false;
  const int rounds = tracked ? options_.track_jump_rounds : options_.cold_jump_rounds;
  const std::vector<double>& turns =
      tracked ? options_.track_heading_turns : options_.cold_heading_turns;
  for (int round = 0; round < rounds && !stopped; ++round) {
    // A later round jumps from the answer the round before it moved to (the runners-up only take
    // part in the first), and comes only after a round that lowered the cost.
    const double round_cost = fit.cost;
    std::vector<BodyParams> jumps =
        tracked ? LimbSwapJumps(model_->skeleton, limbs_, fit.params)
                : KinematicJumps(model_->skeleton, limbs_, model_->up, fit.params);
    if (round == 0)
      for (const BodyParams& r : runners_up)
        for (BodyParams& j : KinematicJumps(model_->skeleton, limbs_, model_->up, r))
          jumps.push_back(std::move(j));
    for (BodyParams& j : HeadingTurns(model_->up, fit.params, turns)) jumps.push_back(std::move(j));
    CoreLog().debug("frame {}: jump round {} tries {} jumps, {} of them heading turns", ctx.frame,
                    round + 1, jumps.size(), turns.size());
    // Jumps that are only refined run on one thread of the team each, all at once, given up
    // against the answer the round started from; searched ones run one after the other with the
    // team's threads, each given up against the best answer so far.
    const auto take = [&](size_t i, BodyFitResult refined) {
      evaluations += refined.evaluations;
      stopped = stopped || refined.stopped;
      if (refined.cost < fit.cost) {
        CoreLog().debug(
            "frame {}: kinematic jump {} of {} (round {}) lowers the cost from {:.5f} to {:.5f}",
            ctx.frame, i + 1, jumps.size(), round + 1, fit.cost, refined.cost);
        fit = std::move(refined);
      }
    };
    if (t.refine_only) {
      BodyFitOptions one = t;
      one.search.threads = 1;
      one.refine_give_up_above = options_.jump_give_up_ratio * fit.objective;
      one.contour.give_up_above = options_.jump_give_up_ratio * fit.outline_energy;
      FitControl control = ctx.Left();
      control.team = nullptr;
      control.progress = nullptr;
      std::vector<absl::StatusOr<BodyFitResult>> refined(jumps.size(),
                                                         absl::UnknownError("not run"));
      ForkJoinTeam* team = ctx.base.team;
      const int workers = std::min<int>(team->size(), static_cast<int>(jumps.size()));
      team->Run(workers, [&](int w) {
        for (size_t i = w; i < jumps.size(); i += workers)
          refined[i] = FitBody(*evaluator_, anatomy_, one, &jumps[i], Eigen::Vector3d::Zero(),
                               control);
      });
      for (size_t i = 0; i < jumps.size(); ++i) {
        if (!refined[i].ok()) return refined[i].status();
        take(i, std::move(*refined[i]));
      }
    } else {
      for (size_t i = 0; i < jumps.size() && !stopped; ++i) {
        t.refine_give_up_above = options_.jump_give_up_ratio * fit.objective;
        t.contour.give_up_above = options_.jump_give_up_ratio * fit.outline_energy;
        SCAPE_ASSIGN_OR_RETURN(BodyFitResult refined, FitBody(*evaluator_, anatomy_, t, &jumps[i],
                                                              Eigen::Vector3d::Zero(), ctx.Left()));
        take(i, std::move(refined));
      }
    }
    if (!(fit.cost < round_cost)) break;
  }
  fit.evaluations = evaluations;
  fit.stopped = fit.stopped || stopped;
  return fit;
}

absl::Status SequenceFitter::UpdateShape(const FrameContext& ctx, BodyFitResult* fit) {
  // The shared shape, until it settles (then the search holds it): fitted to the kept shape frames
  // at once (shape_rounds > 0), or a quality-weighted running mean of the frames' betas.
  const int nb = std::min(options_.cold.betas, model_->NumBetas());
  if (fit->stopped || ctx.shape_settled || fit->params.betas.size() != nb) return absl::OkStatus();
  if (options_.shape_rounds > 0) return FitBatchShape(ctx, fit);
  const double p = MeanOf(fit->per_view, &SilhouetteScore::precision);
  const double r = MeanOf(fit->per_view, &SilhouetteScore::recall);
  const double w = std::max(1e-3, p * r);
  if (shape_.size() != nb) {
    shape_ = fit->params.betas;
    shape_weight_ = w;
  } else {
    shape_ = (shape_weight_ * shape_ + w * fit->params.betas) / (shape_weight_ + w);
    shape_weight_ += w;
  }
  return absl::OkStatus();
}

absl::Status SequenceFitter::FitBatchShape(const FrameContext& ctx, BodyFitResult* fit) {
  // Kept for the batch: this frame's observations and body, in the ring of the last
  // shape_batch_frames frames.
  const size_t window = static_cast<size_t>(options_.shape_batch_frames);
  const size_t slot = shape_next_;
  shape_next_ = (shape_next_ + 1) % window;
  if (shape_evaluators_.size() <= slot) {
    HypothesisEvaluatorOptions eo = options_.evaluator;
    eo.levels = 1;  // the batch refines at full detail only
    eo.low_detail_faces = 0;
    SCAPE_ASSIGN_OR_RETURN(auto e, HypothesisEvaluator::Create(model_, rig_, renderer_, eo));
    shape_evaluators_.push_back(std::move(e));
  }
  SCAPE_RETURN_IF_ERROR(shape_evaluators_[slot]->SetObservations(*ctx.masks));
  if (shape_bodies_.size() <= slot) shape_bodies_.resize(slot + 1);
  shape_bodies_[slot] = fit->params;
  if (shape_bodies_.size() < 2) {
    shape_ = fit->params.betas;
    return absl::OkStatus();
  }
  std::vector<const HypothesisEvaluator*> evaluators;
  for (size_t i = 0; i < shape_bodies_.size(); ++i)
    evaluators.push_back(shape_evaluators_[i].get());
  BodyFitOptions o = ctx.tracked ? options_.track : options_.cold;
  o.betas = std::min(options_.cold.betas, model_->NumBetas());
  o.beta_prior_mean.resize(0);
  SCAPE_ASSIGN_OR_RETURN(
      const SharedShapeResult shared,
      FitSharedShape(evaluators, o, options_.shape_rounds, &shape_bodies_, ctx.Left()));
  CoreLog().debug(
      "frame {}: the shape over {} frames: objective {:.6f} -> {:.6f} in {} rounds, {} "
      "evaluations",
      ctx.frame, shape_bodies_.size(), shared.start_objective, shared.objective, shared.rounds,
      shared.evaluations);
  shape_ = shared.betas;
  fit->params = shape_bodies_[slot];
  fit->cost = shared.costs[slot];
  fit->per_view = shared.per_view[slot];
  fit->evaluations += shared.evaluations;
  fit->stopped = shared.stopped;
  return absl::OkStatus();
}

absl::StatusOr<FrameFitResult> SequenceFitter::MakeFrameFit(const FrameContext& ctx,
                                                            double timestamp_s,
                                                            const BodyFitResult& fit) {
  FrameFitResult out;
  out.frame = ctx.frame;
  out.timestamp_s = timestamp_s;
  out.params = fit.params;
  out.cost = fit.cost;
  out.per_view = fit.per_view;
  out.precision = MeanOf(fit.per_view, &SilhouetteScore::precision);
  out.recall = MeanOf(fit.per_view, &SilhouetteScore::recall);
  out.evaluations = fit.evaluations;
  out.tracked = ctx.tracked;
  out.stopped = fit.stopped;
  out.shape = shape_;
  for (int v = 0; v < rig_.NumCameras(); ++v)
    if (!(*ctx.masks)[v].empty()) out.views.push_back(rig_.cameras[v].name);
  BodyMesh mesh;
  SCAPE_RETURN_IF_ERROR(synthesizer_->Synthesize(fit.params, &mesh));
  const Skeleton& skel = model_->skeleton;
  for (int j = 0; j < skel.NumJoints(); ++j)
    out.joints.emplace_back(skel.joint(j).name, mesh.joints.row(j).transpose());
  out.measurements = MeasurementsOf(ctx.frame, shape_.size() > 0 ? shape_ : fit.params.betas);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - ctx.t0).count();
  return out;
}

const std::vector<std::pair<std::string, double>>& SequenceFitter::MeasurementsOf(
    int frame, const Eigen::VectorXd& shape) {
  // Measured again only when the shape changed.
  if (have_measurements_ && measured_shape_.size() == shape.size() && measured_shape_ == shape)
    return measurements_;
  auto m = MeasureBody(*synthesizer_, shape);
  measurements_.clear();
  if (m.ok()) {
    measurements_ = MeasurementList(*m);
  } else {
    CoreLog().debug("frame {}: no measurements: {}", frame, std::string(m.status().message()));
  }
  measured_shape_ = shape;
  have_measurements_ = true;
  return measurements_;
}

absl::StatusOr<TriMesh> SequenceFitter::SynthesizeMesh(const BodyParams& params) const {
  scape::BodyMesh mesh;
  SCAPE_RETURN_IF_ERROR(synthesizer_->Synthesize(params, &mesh));
  TriMesh out;
  out.vertices = std::move(mesh.vertices);
  out.faces = model_->template_mesh.faces;
  return out;
}

absl::StatusOr<std::vector<cv::Mat>> SequenceFitter::RenderSilhouettes(
    const BodyParams& params) const {
  SCAPE_ASSIGN_OR_RETURN(const TriMesh mesh, SynthesizeMesh(params));
  std::vector<cv::Mat> masks;
  SCAPE_RETURN_IF_ERROR(renderer_->Render(mesh.vertices, mesh.faces, rig_.cameras, &masks));
  return masks;
}

absl::Status SetKnownMeasurements(const ScapeModel& model,
                                  const std::map<std::string, double>& known,
                                  SequenceFitOptions* options) {
  const int nb = std::min(options->cold.betas, model.NumBetas());
  if (known.empty()) {
    options->cold.shape_constraint = options->track.shape_constraint = ShapeConstraint();
    options->known_measurements.clear();
    return absl::OkStatus();
  }
  if (std::min(options->track.betas, model.NumBetas()) != nb)
    return absl::InvalidArgumentError(
        "known measurements: the cold and the tracked fits must search as many betas");
  if (nb == 0) return absl::InvalidArgumentError("known measurements: the fit searches no betas");
  SCAPE_ASSIGN_OR_RETURN(const ShapeConstraint c,
                         KnownMeasurementConstraint(model.controls, known, nb));
  options->cold.shape_constraint = options->track.shape_constraint = c;
  options->known_measurements = known;
  return absl::OkStatus();
}

}  // namespace scape
