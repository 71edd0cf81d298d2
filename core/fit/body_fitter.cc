#include "core/fit/body_fitter.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <utility>
#include <vector>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/fit/kinematic_jumps.h"
#include "core/util/fork_join_team.h"
#include "core/util/log.h"
#include "core/util/status_macros.h"

namespace scape {

absl::Status BodyFitOptions::Validate() const {
  SCAPE_RETURN_IF_ERROR(search.Validate());
  SCAPE_RETURN_IF_ERROR(contour.Validate());
  if (headings < 1 || heading_branches < 1)
    return absl::InvalidArgumentError("BodyFitOptions: headings and heading_branches must be >= 1");
  if (betas < 0) return absl::InvalidArgumentError("BodyFitOptions.betas must be >= 0");
  if (!(pose_prior_stddev > 0) || !(prior_weight >= 0))
    return absl::InvalidArgumentError("BodyFitOptions: pose_prior_stddev > 0, prior_weight >= 0");
  if (!(position_stddev > 0) || !(pose_stddev > 0) || !(beta_stddev > 0))
    return absl::InvalidArgumentError("BodyFitOptions: initial spreads must be > 0");
  if (refine_sweeps < 0 || !(refine_step_scale > 0))
    return absl::InvalidArgumentError(
        "BodyFitOptions: refine_sweeps must be >= 0 and refine_step_scale > 0");
  if (std::isnan(refine_give_up_above))
    return absl::InvalidArgumentError("BodyFitOptions.refine_give_up_above must not be NaN");
  if (!(beta_prior_stddev > 0) || !(motion_prior_stddev > 0))
    return absl::InvalidArgumentError(
        "BodyFitOptions: beta_prior_stddev and motion_prior_stddev must be > 0");
  if (!(coarse_fraction >= 0 && coarse_fraction <= medium_fraction && medium_fraction <= 1))
    return absl::InvalidArgumentError(
        "BodyFitOptions: need 0 <= coarse_fraction <= medium_fraction <= 1");
  return absl::OkStatus();
}

absl::StatusOr<Eigen::Vector3d> SilhouetteCentre(const CameraRig& rig,
                                                 const std::vector<cv::Mat>& masks) {
  if (static_cast<int>(masks.size()) != rig.NumCameras())
    return absl::InvalidArgumentError("silhouette centre: one mask per camera is needed");
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  int views = 0;
  for (int v = 0; v < rig.NumCameras(); ++v) {
    if (masks[v].empty()) continue;
    const cv::Moments m = cv::moments(masks[v], true);
    if (m.m00 < 1) continue;
    const Camera& c = rig.cameras[v];
    // The ray through the centroid (distortion ignored: a starting point, refined by the search).
    const Eigen::Vector3d pixel(m.m10 / m.m00, m.m01 / m.m00, 1.0);
    const Eigen::Vector3d d =
        (c.cam_from_world.rotation.transpose() * c.K.inverse() * pixel).normalized();
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - d * d.transpose();
    a += p;
    b += p * c.Center();
    ++views;
  }
  if (views < 2)
    return absl::FailedPreconditionError(
        "silhouette centre: at least two views with a foreground are needed");
  return Eigen::Vector3d(a.ldlt().solve(b));
}

namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

// Whether a fit started at t0 must stop: cancelled, or past its budget.
bool OutOfTime(const FitControl& control, double budget, Clock::time_point t0) {
  if (control.cancel != nullptr && control.cancel->load(std::memory_order_relaxed)) return true;
  return budget > 0 && Seconds(t0) > budget;
}

// A deterministic pattern search (Hooke and Jeeves) on `cost` over the `free` dimensions of x:
// each sweep tries x ± step_i along every free dimension in turn (both in parallel when threads
// allow) and moves to the better one when it lowers the cost; a sweep that moved is followed by
// pattern moves along its net step, doubled while they lower the cost, so a valley that runs
// across the axes (heading against translation, or shape coefficients against each other) is
// followed in a few evaluations instead of many sweeps. Steps halve after each level. Stops early
// on cancellation or when out of time, and gives up after a level whose cost is above `give_up`.
struct RefineResult {
  Eigen::VectorXd x;
  double cost = 0;
  int64_t evaluations = 0;
  bool stopped = false;
};

// The longest pattern move, in net steps of the sweep before it.
constexpr double kMaxPatternStretch = 8;

RefineResult PatternSearch(const SearchCost& cost, Eigen::VectorXd x, double fx,
                           const std::vector<int>& free, const Eigen::VectorXd& steps,
                           const Eigen::VectorXd& lower, const Eigen::VectorXd& upper, int sweeps,
                           int levels, int threads, double give_up,
                           const std::function<bool()>& out_of_time, ForkJoinTeam* team) {
  RefineResult r;
  for (int level = 0; level < levels && !r.stopped; ++level) {
    if (level > 0 && fx > give_up) break;
    const double scale = std::ldexp(1.0, -level);
    for (int sweep = 0; sweep < sweeps && !r.stopped; ++sweep) {
      bool moved = false;
      const Eigen::VectorXd swept_from = x;
      for (int i : free) {
        if (out_of_time()) {
          r.stopped = true;
          break;
        }
        const double h = steps[i] * scale;
        Eigen::VectorXd xp = x, xm = x;
        xp[i] = std::min(upper[i], x[i] + h);
        xm[i] = std::max(lower[i], x[i] - h);
        double cp = std::numeric_limits<double>::infinity(), cm = cp;
        if (threads > 1) {
          team->Run(2, [&](int w) { (w == 0 ? cp : cm) = cost(w == 0 ? xp : xm); });
        } else {
          cp = cost(xp);
          cm = cost(xm);
        }
        r.evaluations += 2;
        if (cp < fx && cp <= cm) {
          x = xp;
          fx = cp;
          moved = true;
        } else if (cm < fx) {
          x = xm;
          fx = cm;
          moved = true;
        }
      }
      if (!moved) break;
      // Pattern moves: x + t·(x − swept_from) for t = 1, 2, 4, … while each lowers the cost.
      const Eigen::VectorXd direction = x - swept_from;
      for (double t = 1; t <= kMaxPatternStretch && !r.stopped; t *= 2) {
        if (out_of_time()) {
          r.stopped = true;
          break;
        }
        const Eigen::VectorXd xt = (x + t * direction).cwiseMax(lower).cwiseMin(upper);
        const double ct = cost(xt);
        ++r.evaluations;
        if (!(ct < fx)) break;
        x = xt;
        fx = ct;
      }
    }
  }
  r.x = std::move(x);
  r.cost = fx;
  return r;
}

// InvalidArgument unless `anatomy` fits `skeleton`: sides and mirrors one per joint or none,
// indices of its joints and DOFs, the relaxed pose #DOF or empty.
absl::Status CheckAnatomy(const SkeletonAnatomy& anatomy, const Skeleton& skeleton) {
  const size_t joints = skeleton.NumJoints();
  if ((!anatomy.sides.empty() && anatomy.sides.size() != joints) ||
      (!anatomy.mirrors.empty() && anatomy.mirrors.size() != joints))
    return absl::InvalidArgumentError(
        absl::StrCat("anatomy: sides and mirrors need one entry per joint (", joints, ") or none"));
  for (const int m : anatomy.mirrors)
    if (m < -1 || m >= static_cast<int>(joints))
      return absl::InvalidArgumentError(absl::StrCat("anatomy: no joint ", m, " to mirror"));
  for (const int dof : anatomy.stride_dofs)
    if (dof < 0 || dof >= skeleton.NumPoseDofs())
      return absl::InvalidArgumentError(
          absl::StrCat("anatomy: stride DOF ", dof, " outside [0, ", skeleton.NumPoseDofs(), ")"));
  if (anatomy.relaxed_pose.size() != 0 && anatomy.relaxed_pose.size() != skeleton.NumPoseDofs())
    return absl::InvalidArgumentError(
        absl::StrCat("anatomy: the relaxed pose has ", anatomy.relaxed_pose.size(),
                     " entries, the skeleton ", skeleton.NumPoseDofs(), " DOFs"));
  return absl::OkStatus();
}

// Which parameters a stage of the search moves.
enum class Free { kTorso, kLimbs, kAll };

// One stage of the coarse-to-fine search: its name (FitProgress.stage), its layers, how its
// hypotheses are evaluated, and what it moves.
struct Stage {
  const char* name;
  int layers;
  EvaluationLevel level;
  Free free;
};

// A state of the chained searches: the search vector, each dimension's proposal spread for the
// next stage, and the cost its last stage ended at (at that stage's level).
struct Branch {
  Eigen::VectorXd current, stddev;
  double cost = 0;
  bool stopped = false;
  bool stride = false;  // a cold start's hypothesis whose first stage searched the stride
};

// Keeps the `n` lowest-cost branches, in order (ties keep their order).
void KeepBest(std::vector<Branch>* branches, size_t n) {
  std::stable_sort(branches->begin(), branches->end(),
                   [](const Branch& x, const Branch& y) { return x.cost < y.cost; });
  branches->resize(std::min(branches->size(), n));
}

// How the search vector divides among the stages of partitioned sampling: the torso (the root,
// the joints of no limb chain, and the shape), each limb chain, and the stride.
struct Partition {
  std::vector<char> is_torso, is_beta, is_stride;  // one per search-vector dimension
  std::vector<std::vector<int>> chains;            // each limb chain's search-vector dimensions
  bool fix_betas = false;                          // the betas are never free

  Partition(const Skeleton& skel, const SkeletonAnatomy& anatomy, const ParameterLayout& layout,
            bool fix) {
    const int d = layout.Size(), nd = layout.num_dofs, nb = layout.num_betas;
    fix_betas = fix;
    const std::vector<std::vector<int>> limb_joints = LimbChains(skel, anatomy);
    std::vector<char> in_limb(skel.NumJoints(), 0);
    for (const std::vector<int>& joints : limb_joints)
      for (const int j : joints) in_limb[j] = 1;
    is_torso.assign(d, 0);
    is_beta.assign(d, 0);
    is_stride.assign(d, 0);
    for (int i = 0; i < 6; ++i) is_torso[i] = 1;
    for (int j = 1; j < skel.NumJoints(); ++j)
      for (size_t k = 0; k < skel.joint(j).dofs.size(); ++k)
        is_torso[6 + skel.DofOffset(j) + k] = in_limb[j] ? 0 : 1;
    for (const int dof : anatomy.stride_dofs) is_stride[6 + dof] = 1;
    for (int b = 0; b < nb; ++b) is_beta[6 + nd + b] = 1;
    for (const std::vector<int>& joints : limb_joints) {
      chains.emplace_back();
      for (const int j : joints)
        for (size_t k = 0; k < skel.joint(j).dofs.size(); ++k)
          chains.back().push_back(6 + skel.DofOffset(j) + static_cast<int>(k));
    }
  }

  // The dimensions a stage moving `free` searches, ascending; `stride`: a torso stage searches
  // the stride too.
  std::vector<int> Dims(Free free, bool stride = false) const {
    std::vector<int> dims;
    for (int i = 0; i < static_cast<int>(is_torso.size()); ++i) {
      if (is_beta[i] && fix_betas) continue;
      const bool torso = is_torso[i] || is_beta[i];
      if (free == Free::kAll || (free == Free::kTorso) == torso ||
          (free == Free::kTorso && stride && is_stride[i]))
        dims.push_back(i);
    }
    return dims;
  }
};

// One call of FitBody: what its stages read (the evaluator, the options, the space searched and
// its partition) and what they share (the search vector the costs read held dimensions from, the
// next search's seed, the layers done, the result so far). One method per stage, called in the
// order FitBody lists them.
class BodySearch {
 public:
  BodySearch(const HypothesisEvaluator& evaluator, const SkeletonAnatomy& anatomy,
             const BodyFitOptions& options, const FitControl& control, ForkJoinTeam* team,
             Clock::time_point t0)
      : evaluator_(evaluator),
        options_(options),
        control_(control),
        team_(team),
        t0_(t0),
        budget_(TimeBudget(options, control)),
        skel_(evaluator.synthesizer().model().skeleton),
        layout_{skel_.NumPoseDofs(),
                std::min(options.betas, evaluator.synthesizer().model().NumBetas()),
                options.shape_constraint},
        partition_(skel_, anatomy, layout_, options.fix_betas),
        next_seed_(options.search.seed) {
    const int nb = layout_.num_betas;
    beta_mean_ = options.beta_prior_mean.size() == 0
                     ? Eigen::VectorXd::Zero(nb)
                     : Eigen::VectorXd(options.beta_prior_mean.head(nb));
    layout_.Bounds(skel_, &lower_, &upper_);
    // Coarse to fine: three chained searches; in hierarchical mode over torso, limbs, then all.
    const int layers = options.search.layers;
    const int coarse = static_cast<int>(std::lround(options.coarse_fraction * layers));
    const int medium = static_cast<int>(std::lround(options.medium_fraction * layers)) - coarse;
    const int fine = layers - coarse - medium;
    const bool have_lod = evaluator.low_detail() != nullptr;
    const int top = evaluator.NumLevels() - 1;
    const bool h = options.hierarchical;
    stages_ = {{{"coarse", coarse, {std::min(2, top), have_lod}, h ? Free::kTorso : Free::kAll},
                {"medium", medium, {std::min(1, top), have_lod}, h ? Free::kLimbs : Free::kAll},
                {"fine", fine, {0, false}, Free::kAll}}};
    // Whether a limb stage follows the heading hypotheses (hierarchical, with limbs to search).
    rank_after_limbs_ = h && partition_.chains.size() > 1 && medium > 0;
  }

  // The first branch: around the start, or without one around the silhouette centre `centre`
  // with the heading searched; a metre around either.
  Branch StartBranch(const BodyParams* start, const Eigen::Vector3d& centre);
  // The coarse, medium and fine stages over the branches (a cold start's first stage once per
  // heading hypothesis, the limb stage one chain at a time); stops at the first stage that ran
  // out of time.
  absl::Status SearchStages(bool cold, std::vector<Branch>* branches);
  // Moves to the best branch at full detail (the others become the alternatives), or to the
  // start when that costs less; sets search_cost and objective there.
  void ChooseBranch(const std::vector<Branch>& branches, const BodyParams* start);
  // The fit on the outlines from there (BodyFitOptions.contour), kept when it lowers the
  // objective.
  absl::Status FitOutlines();
  // The local refinement from there (BodyFitOptions.refine_sweeps).
  absl::Status Refine();
  // The result at the answer, with its full-detail cost and per-view scores.
  absl::StatusOr<BodyFitResult> Finish();

 private:
  absl::Status HeadingHypotheses(const Stage& stage, int layers, std::vector<Branch>* branches,
                                 int* headings_tried);
  absl::Status LimbStage(const Stage& stage, int layers, int headings_tried,
                         std::vector<Branch>* branches);
  // One annealed search of `dims` for `branch`, its other dimensions held; `heading_sd` > 0
  // recentres the heading by `heading_offset` with at most that spread.
  absl::Status RunStage(const Stage& stage, int layers, const std::vector<int>& dims,
                        double heading_offset, double heading_sd, int particles, Branch* branch);
  // The objective of the sub-vector of `dims`, the others read from current_, at `level`.
  SearchCost CostOf(const EvaluationLevel& level, const std::vector<int>& dims);
  // The full-detail objective (image cost plus prior) of a search vector.
  double ObjectiveAt(const Eigen::VectorXd& x);
  // The negative log prior of a search vector (BodyFitOptions' priors), before prior_weight.
  double NegLogPrior(const Eigen::VectorXd& x) const;
  // The same as independent quadratics (up to a constant).
  DiagonalPrior PriorQuadratics() const;
  void ReportProgress(const char* stage, double best_cost, int64_t evaluations) const;

  const HypothesisEvaluator& evaluator_;
  const BodyFitOptions& options_;
  const FitControl& control_;
  ForkJoinTeam* const team_;
  const Clock::time_point t0_;
  const double budget_;
  const Skeleton& skel_;
  const ParameterLayout layout_;
  const Partition partition_;
  Eigen::VectorXd beta_mean_;
  Eigen::VectorXd lower_, upper_;
  std::array<Stage, 3> stages_;
  bool rank_after_limbs_ = false;

  Eigen::VectorXd current_;  // the search vector; a stage's cost reads its held dimensions here
  uint64_t next_seed_;
  int layers_done_ = 0;
  std::atomic<bool> failed_{false};
  BodyFitResult result_;
  // The last ObjectiveAt: its search vector, image cost and per-view scores (Finish reuses them).
  Eigen::VectorXd last_x_;
  double last_cost_ = 0;
  std::vector<SilhouetteScore> last_per_view_;
};

double BodySearch::NegLogPrior(const Eigen::VectorXd& x) const {
  const int nd = layout_.num_dofs, nb = layout_.num_betas;
  const double s2 = options_.pose_prior_stddev * options_.pose_prior_stddev;
  const double b2 = options_.beta_prior_stddev * options_.beta_prior_stddev;
  const double m2 = options_.motion_prior_stddev * options_.motion_prior_stddev;
  double p = 0.5 * x.segment(6, nd).squaredNorm() / s2 +
             0.5 * (x.segment(6 + nd, nb) - beta_mean_).squaredNorm() / b2;
  if (options_.motion_prior_mean.size() != 0)
    p += 0.5 * (x.segment(6, nd) - options_.motion_prior_mean).squaredNorm() / m2;
  return p;
}

DiagonalPrior BodySearch::PriorQuadratics() const {
  const int d = layout_.Size(), nd = layout_.num_dofs, nb = layout_.num_betas;
  DiagonalPrior p;
  p.hessian = Eigen::VectorXd::Zero(d);
  p.centre = Eigen::VectorXd::Zero(d);
  const double s2 = options_.pose_prior_stddev * options_.pose_prior_stddev;
  const double b2 = options_.beta_prior_stddev * options_.beta_prior_stddev;
  const double m2 = options_.motion_prior_stddev * options_.motion_prior_stddev;
  const bool motion = options_.motion_prior_mean.size() != 0;
  for (int i = 0; i < nd; ++i) {
    // 1/s²·θ² + 1/m²·(θ − m)² = (1/s² + 1/m²)·(θ − c)² + const, c = (m/m²) / (1/s² + 1/m²).
    p.hessian[6 + i] = 1 / s2 + (motion ? 1 / m2 : 0.0);
    p.centre[6 + i] = motion ? options_.motion_prior_mean[i] / m2 / p.hessian[6 + i] : 0.0;
  }
  p.hessian.segment(6 + nd, nb).setConstant(1 / b2);
  p.centre.segment(6 + nd, nb) = beta_mean_;
  return p;
}

SearchCost BodySearch::CostOf(const EvaluationLevel& level, const std::vector<int>& dims) {
  return [this, level, dims](const Eigen::VectorXd& sub) {
    Eigen::VectorXd x = current_;
    for (size_t k = 0; k < dims.size(); ++k) x[dims[k]] = sub[k];
    auto c = evaluator_.Evaluate(layout_.FromVector(x), level);
    if (!c.ok()) {
      failed_ = true;
      return 1e9;
    }
    return *c + options_.prior_weight * NegLogPrior(x);
  };
}

double BodySearch::ObjectiveAt(const Eigen::VectorXd& x) {
  auto c = evaluator_.Evaluate(layout_.FromVector(x), {0, false}, &last_per_view_);
  if (!c.ok()) {
    failed_ = true;
    return 1e9;
  }
  last_x_ = x;
  last_cost_ = *c;
  return *c + options_.prior_weight * NegLogPrior(x);
}

void BodySearch::ReportProgress(const char* stage, double best_cost, int64_t evaluations) const {
  FitProgress p;
  p.frame = control_.frame;
  p.stage = stage;
  p.layer = layers_done_;
  p.layers = options_.search.layers;
  p.best_cost = best_cost;
  p.evaluations = evaluations;
  control_.progress(p);
}

Branch BodySearch::StartBranch(const BodyParams* start, const Eigen::Vector3d& centre) {
  const int d = layout_.Size(), nd = layout_.num_dofs, nb = layout_.num_betas;
  Eigen::VectorXd mean, stddev(d);
  if (start != nullptr) {
    mean = layout_.ToVector(*start);
    stddev.segment<3>(0).setConstant(0.3 * options_.position_stddev);
    stddev.segment<3>(3).setConstant(0.1);
    stddev.segment(6, nd).setConstant(0.3 * options_.pose_stddev);
    stddev.segment(6 + nd, nb).setConstant(0.3 * options_.beta_stddev);
  } else {
    BodyParams p;
    p.transl = centre - skel_.joint(0).rest_position;
    p.betas = beta_mean_;
    if (options_.initial_pose.size() == nd) p.body_pose = options_.initial_pose;
    mean = layout_.ToVector(p);
    stddev.segment<3>(0).setConstant(options_.position_stddev);
    stddev.segment<3>(3) << 0.05, 0.05, 1.5;  // the heading searched
    stddev.segment(6, nd).setConstant(options_.pose_stddev);
    stddev.segment(6 + nd, nb).setConstant(options_.beta_stddev);
  }
  lower_.segment<3>(0) = mean.segment<3>(0).array() - 1.0;
  upper_.segment<3>(0) = mean.segment<3>(0).array() + 1.0;
  Branch branch;
  branch.current = mean.cwiseMax(lower_).cwiseMin(upper_);
  branch.stddev = stddev;
  current_ = branch.current;
  return branch;
}

absl::Status BodySearch::RunStage(const Stage& stage, int layers, const std::vector<int>& dims,
                                  double heading_offset, double heading_sd, int particles,
                                  Branch* branch) {
  const int n = static_cast<int>(dims.size());
  current_ = branch->current;
  SearchSpace space;
  space.lower.resize(n);
  space.upper.resize(n);
  space.mean.resize(n);
  space.stddev.resize(n);
  for (int k = 0; k < n; ++k) {
    space.lower[k] = lower_[dims[k]];
    space.upper[k] = upper_[dims[k]];
    space.mean[k] = branch->current[dims[k]];
    space.stddev[k] = std::max(branch->stddev[dims[k]], 1e-4);
    if (dims[k] == ParameterLayout::kHeading && heading_sd > 0) {
      space.mean[k] += heading_offset;
      space.stddev[k] = std::min(space.stddev[k], heading_sd);
    }
  }
  AnnealedSearchOptions so = options_.search;
  so.layers = layers;
  so.particles = particles;
  so.seed = next_seed_++;
  so.time_budget_s = TimeLeft(budget_, t0_);
  if (control_.progress) {
    so.on_layer = [this, name = stage.name](int, const SearchLayer& info, int64_t evaluations) {
      ++layers_done_;
      ReportProgress(name, info.best_cost, result_.evaluations + evaluations);
    };
  }
  SCAPE_ASSIGN_OR_RETURN(
      SearchResult r, AnnealedSearch(CostOf(stage.level, dims), space, so, control_.cancel, team_));
  if (failed_) return absl::InternalError("fit: an evaluation failed");
  result_.evaluations += r.evaluations;
  for (int k = 0; k < n; ++k) {
    branch->current[dims[k]] = r.best[k];
    branch->stddev[dims[k]] = r.stddev[k];
  }
  branch->cost = r.best_cost;
  branch->stopped = r.stopped;
  return absl::OkStatus();
}

absl::Status BodySearch::SearchStages(bool cold, std::vector<Branch>* branches) {
  int carried = 0;         // layers of a stage with nothing to search go to the next one
  int headings_tried = 1;  // heading hypotheses of a cold start's first stage
  bool first_stage = true;
  for (const Stage& stage : stages_) {
    const std::vector<int> dims = partition_.Dims(stage.free);
    if (stage.layers + carried <= 0) continue;
    if (dims.empty()) {
      carried += stage.layers;
      continue;
    }
    const int layers = stage.layers + carried;
    carried = 0;
    const bool heading_free =
        std::find(dims.begin(), dims.end(), ParameterLayout::kHeading) != dims.end();
    if (cold && first_stage && heading_free && options_.headings > 1) {
      SCAPE_RETURN_IF_ERROR(HeadingHypotheses(stage, layers, branches, &headings_tried));
    } else if (stage.free == Free::kLimbs && partition_.chains.size() > 1) {
      SCAPE_RETURN_IF_ERROR(LimbStage(stage, layers, headings_tried, branches));
    } else {
      for (Branch& b : *branches)
        SCAPE_RETURN_IF_ERROR(RunStage(stage, layers, dims, 0, 0, options_.search.particles, &b));
    }
    first_stage = false;
    bool stopped = false;
    for (const Branch& b : *branches) stopped = stopped || b.stopped;
    if (stopped) {
      result_.stopped = true;
      break;
    }
  }
  return absl::OkStatus();
}

absl::Status BodySearch::HeadingHypotheses(const Stage& stage, int layers,
                                           std::vector<Branch>* branches, int* headings_tried) {
  // A cold start's first stage runs once per heading hypothesis, and the best `heading_branches`
  // go on through the later stages: a body seen from behind casts nearly the silhouettes of one
  // seen from the front, and the torso alone cannot tell them apart. With a limb stage to rank
  // them, each heading runs twice: with the legs held at the start pose and with the stride
  // searched beside the torso (see BodyFitOptions::headings).
  std::vector<Branch> out;
  const int legs = rank_after_limbs_ ? 2 : 1;
  const std::vector<int> dims = partition_.Dims(stage.free);
  const std::vector<int> stride_dims = partition_.Dims(stage.free, true);
  for (int hyp = 0; hyp < options_.headings && (out.empty() || !out.back().stopped); ++hyp) {
    const double offset = 2 * std::numbers::pi * hyp / options_.headings;
    for (int stride = 0; stride < legs; ++stride) {
      Branch b = (*branches)[0];
      b.stride = stride;
      SCAPE_RETURN_IF_ERROR(RunStage(stage, layers, stride ? stride_dims : dims, offset,
                                     std::numbers::pi / options_.headings,
                                     options_.search.particles, &b));
      CoreLog().debug(
          "frame {}: heading hypothesis {:.2f} rad{} ends its first stage at heading {:.3f}, "
          "cost {:.5f}",
          control_.frame, offset, stride ? " (stride)" : "", b.current[ParameterLayout::kHeading],
          b.cost);
      out.push_back(std::move(b));
      if (out.back().stopped) break;
    }
  }
  // With limbs to search, every hypothesis goes on through the limb stage and the ranking waits
  // for it: the arms held at the start pose still turn the torso away, and the stride hypothesis
  // always wins a first stage that searches more.
  *headings_tried = static_cast<int>(out.size()) / legs;
  KeepBest(&out, rank_after_limbs_ ? out.size() : options_.heading_branches);
  *branches = std::move(out);
  return absl::OkStatus();
}

absl::Status BodySearch::LimbStage(const Stage& stage, int layers, int headings_tried,
                                   std::vector<Branch>* branches) {
  // One limb at a time, each with half the particles (its space is a quarter of the limbs'),
  // shared among a cold start's headings as if there were `heading_branches` (a heading's stride
  // hypothesis gets as many as the one with its legs held).
  int particles = std::max(8, options_.search.particles / 2);
  const size_t keep = options_.heading_branches;  // >= 1 (Validate)
  if (headings_tried > static_cast<int>(keep))
    particles = std::max(8, particles * static_cast<int>(keep) / headings_tried);
  for (Branch& b : *branches) {
    for (const std::vector<int>& chain : partition_.chains) {
      SCAPE_RETURN_IF_ERROR(RunStage(stage, layers, chain, 0, 0, particles, &b));
      if (b.stopped) break;
    }
    if (b.stopped) break;
  }
  if (branches->size() > keep) {
    for (const Branch& b : *branches)
      CoreLog().debug(
          "frame {}: a heading branch at {:.3f} rad{} ends the limb stage at cost {:.5f}",
          control_.frame, b.current[ParameterLayout::kHeading], b.stride ? " (stride)" : "",
          b.cost);
    KeepBest(branches, keep);
  }
  return absl::OkStatus();
}

void BodySearch::ChooseBranch(const std::vector<Branch>& branches, const BodyParams* start) {
  std::vector<std::pair<double, int>> ranked;
  for (size_t i = 0; i < branches.size(); ++i)
    ranked.emplace_back(ObjectiveAt(branches[i].current), static_cast<int>(i));
  std::stable_sort(ranked.begin(), ranked.end());
  for (size_t i = 1; i < ranked.size(); ++i)
    result_.alternatives.push_back(layout_.FromVector(branches[ranked[i].second].current));
  current_ = branches[ranked[0].second].current;
  if (start != nullptr) {
    // Never worse than the starting body (the coarse stages judge at low resolution).
    const Eigen::VectorXd s = layout_.ToVector(*start).cwiseMax(lower_).cwiseMin(upper_);
    const double cs = ObjectiveAt(s);
    const double cc = ObjectiveAt(current_);
    if (cs < cc) current_ = s;
  }
  result_.search_cost = ObjectiveAt(current_);
  result_.objective = result_.search_cost;
}

absl::Status BodySearch::FitOutlines() {
  if (options_.contour.iterations <= 0 || result_.stopped) return absl::OkStatus();
  SCAPE_ASSIGN_OR_RETURN(
      const ContourFitResult fit,
      FitContours(evaluator_, layout_, current_, partition_.Dims(Free::kAll), lower_, upper_,
                  PriorQuadratics(), options_.prior_weight, options_.contour,
                  [this] { return OutOfTime(control_, budget_, t0_); }, team_));
  const double objective = ObjectiveAt(fit.x);
  if (failed_) return absl::InternalError("fit: an evaluation failed");
  result_.contour_evaluations = fit.syntheses + 1;
  result_.evaluations += result_.contour_evaluations;
  result_.stopped = fit.stopped;
  CoreLog().debug("frame {}: outline fit: {} iterations ({} accepted), {} syntheses, energy "
                  "{:.6f} -> {:.6f}, objective {:.6f} -> {:.6f}, at {:.3f} s",
                  control_.frame, fit.iterations, fit.accepted, fit.syntheses, fit.start_energy,
                  fit.energy, result_.objective, objective, Seconds(t0_));
  if (objective < result_.objective) {
    current_ = fit.x;
    result_.objective = objective;
    result_.outline_energy = fit.energy;
  } else {
    result_.outline_energy = fit.start_energy;
  }
  if (control_.progress) ReportProgress("outline", result_.objective, result_.evaluations);
  return absl::OkStatus();
}

absl::Status BodySearch::Refine() {
  if (options_.refine_sweeps <= 0 || result_.stopped) return absl::OkStatus();
  const int d = layout_.Size(), nd = layout_.num_dofs, nb = layout_.num_betas;
  // Steps of 1 cm, 0.05 rad and 0.1σ, scaled, halving 3 times.
  Eigen::VectorXd steps(d);
  steps.segment<3>(0).setConstant(0.01);
  steps.segment(3, 3 + nd).setConstant(0.05);
  steps.segment(6 + nd, nb).setConstant(0.1);
  steps *= options_.refine_step_scale;
  // The cost maps the whole vector: the refinement moves in it.
  std::vector<int> all_dims(d);
  for (int i = 0; i < d; ++i) all_dims[i] = i;
  RefineResult rr = PatternSearch(
      CostOf({0, false}, all_dims), current_, result_.objective, partition_.Dims(Free::kAll),
      steps, lower_, upper_, options_.refine_sweeps, 4, options_.search.threads,
      options_.refine_give_up_above, [this] { return OutOfTime(control_, budget_, t0_); }, team_);
  if (failed_) return absl::InternalError("fit: an evaluation failed");
  current_ = rr.x;
  result_.objective = rr.cost;
  result_.refine_evaluations = rr.evaluations;
  result_.evaluations += rr.evaluations;
  result_.stopped = rr.stopped;
  if (control_.progress) ReportProgress("refine", rr.cost, result_.evaluations);
  return absl::OkStatus();
}

absl::StatusOr<BodyFitResult> BodySearch::Finish() {
  result_.params = layout_.FromVector(current_);
  if (last_x_.size() == current_.size() && last_x_ == current_) {
    result_.cost = last_cost_;
    result_.per_view = last_per_view_;
  } else {
    SCAPE_ASSIGN_OR_RETURN(result_.cost,
                           evaluator_.Evaluate(result_.params, {0, false}, &result_.per_view));
  }
  result_.seconds = Seconds(t0_);
  return std::move(result_);
}

// InvalidArgument naming the first of the options' vectors whose size does not fit the model.
absl::Status CheckSizes(const BodyFitOptions& options, const ParameterLayout& layout) {
  const int nd = layout.num_dofs, nb = layout.num_betas;
  if (options.initial_pose.size() != 0 && options.initial_pose.size() != nd)
    return absl::InvalidArgumentError(absl::StrCat("BodyFitOptions.initial_pose has ",
                                                   options.initial_pose.size(),
                                                   " entries, the skeleton has ", nd, " DOFs"));
  if (options.beta_prior_mean.size() != 0 && options.beta_prior_mean.size() < nb)
    return absl::InvalidArgumentError(absl::StrCat("BodyFitOptions.beta_prior_mean has ",
                                                   options.beta_prior_mean.size(),
                                                   " entries, the fit searches ", nb, " betas"));
  if (options.motion_prior_mean.size() != 0 && options.motion_prior_mean.size() != nd)
    return absl::InvalidArgumentError(absl::StrCat("BodyFitOptions.motion_prior_mean has ",
                                                   options.motion_prior_mean.size(),
                                                   " entries, the skeleton has ", nd, " DOFs"));
  return CheckShapeConstraint(options.shape_constraint, nb);
}

}  // namespace

absl::Status CheckShapeConstraint(const ShapeConstraint& c, int num_betas) {
  if (c.empty()) return absl::OkStatus();
  if (c.offset.size() != num_betas || c.projector.rows() != num_betas ||
      c.projector.cols() != num_betas)
    return absl::InvalidArgumentError(absl::StrCat("BodyFitOptions.shape_constraint is over ",
                                                   c.offset.size(), " betas, the fit searches ",
                                                   num_betas));
  if (!c.offset.allFinite() || !c.projector.allFinite())
    return absl::InvalidArgumentError("BodyFitOptions.shape_constraint is not finite");
  return absl::OkStatus();
}

double TimeBudget(const BodyFitOptions& options, const FitControl& control) {
  const double own = options.search.time_budget_s;
  if (control.time_budget_s > 0)
    return own > 0 ? std::min(own, control.time_budget_s) : control.time_budget_s;
  return own;
}

double TimeLeft(double budget, std::chrono::steady_clock::time_point since) {
  return budget > 0 ? std::max(1e-3, budget - Seconds(since)) : 0;
}

absl::StatusOr<BodyFitResult> FitBody(const HypothesisEvaluator& evaluator,
                                      const SkeletonAnatomy& anatomy, const BodyFitOptions& options,
                                      const BodyParams* start, const Eigen::Vector3d& centre,
                                      const FitControl& control) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  std::optional<ForkJoinTeam> own_team;
  SCAPE_ASSIGN_OR_RETURN(ForkJoinTeam* const team,
                         TeamFor(control.team, options.search.threads, &own_team, "fit"));
  if (options.fix_betas && start == nullptr)
    return absl::InvalidArgumentError("BodyFitOptions.fix_betas needs a starting body");
  if (options.refine_only && start == nullptr)
    return absl::InvalidArgumentError("BodyFitOptions.refine_only needs a starting body");
  const auto t0 = Clock::now();
  const ScapeModel& model = evaluator.synthesizer().model();
  SCAPE_RETURN_IF_ERROR(CheckSizes(
      options,
      ParameterLayout{model.skeleton.NumPoseDofs(), std::min(options.betas, model.NumBetas()),
                      options.shape_constraint}));
  SCAPE_RETURN_IF_ERROR(CheckAnatomy(anatomy, model.skeleton));

  BodySearch search(evaluator, anatomy, options, control, team, t0);
  std::vector<Branch> branches = {search.StartBranch(start, centre)};
  if (!options.refine_only) SCAPE_RETURN_IF_ERROR(search.SearchStages(start == nullptr, &branches));
  search.ChooseBranch(branches, start);
  SCAPE_RETURN_IF_ERROR(search.FitOutlines());
  SCAPE_RETURN_IF_ERROR(search.Refine());
  return search.Finish();
}

absl::StatusOr<SharedShapeResult> FitSharedShape(
    const std::vector<const HypothesisEvaluator*>& evaluators, const BodyFitOptions& options,
    int rounds, std::vector<BodyParams>* bodies, const FitControl& control) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  if (bodies == nullptr || bodies->empty() || evaluators.size() != bodies->size())
    return absl::InvalidArgumentError("shared shape: one evaluator per body, at least one body");
  if (rounds < 1) return absl::InvalidArgumentError("shared shape: rounds must be >= 1");
  for (const HypothesisEvaluator* e : evaluators)
    if (e == nullptr) return absl::InvalidArgumentError("shared shape: a null evaluator");
  const auto t0 = Clock::now();
  const ScapeModel& model = evaluators[0]->synthesizer().model();
  const int nb = std::min(options.betas, model.NumBetas());
  const int frames = static_cast<int>(bodies->size());
  for (int f = 0; f < frames; ++f) {
    SCAPE_RETURN_IF_ERROR(model.skeleton.CheckParams((*bodies)[f], model.NumBetas()));
    if ((*bodies)[f].betas.size() < nb)
      return absl::InvalidArgumentError(absl::StrCat(
          "shared shape: body ", f, " has ", (*bodies)[f].betas.size(), " betas, ", nb, " needed"));
  }
  if (options.beta_prior_mean.size() != 0 && options.beta_prior_mean.size() < nb)
    return absl::InvalidArgumentError(absl::StrCat("BodyFitOptions.beta_prior_mean has ",
                                                   options.beta_prior_mean.size(),
                                                   " entries, the fit searches ", nb, " betas"));
  std::optional<ForkJoinTeam> own_team;
  SCAPE_ASSIGN_OR_RETURN(ForkJoinTeam* const team,
                         TeamFor(control.team, options.search.threads, &own_team, "shared shape"));
  SCAPE_RETURN_IF_ERROR(CheckShapeConstraint(options.shape_constraint, nb));
  const ShapeConstraint& known = options.shape_constraint;
  const Eigen::VectorXd beta_mean = options.beta_prior_mean.size() == 0
                                        ? Eigen::VectorXd::Zero(nb)
                                        : Eigen::VectorXd(options.beta_prior_mean.head(nb));
  const double s2 = options.pose_prior_stddev * options.pose_prior_stddev;
  const double b2 = options.beta_prior_stddev * options.beta_prior_stddev;
  const double budget = TimeBudget(options, control);
  const auto out_of_time = [&] { return OutOfTime(control, budget, t0); };

  // The batch objective of shared betas with every frame's body held: the frames' objectives
  // (image cost + pose prior) are independent evidence and add up, the one shape's prior counts
  // once; divided by the frames, so that one frame's batch objective is its own fit's.
  std::atomic<bool> failed{false};
  const SearchCost objective = [&](const Eigen::VectorXd& betas) {
    double total = 0;
    for (int f = 0; f < frames; ++f) {
      BodyParams p = (*bodies)[f];
      p.betas = known.Apply(betas);
      auto c = evaluators[f]->Evaluate(p, {0, false});
      if (!c.ok()) {
        failed = true;
        return 1e9;
      }
      total += *c + options.prior_weight * 0.5 * p.body_pose.squaredNorm() / s2;
    }
    return (total + options.prior_weight * 0.5 * (betas - beta_mean).squaredNorm() / b2) / frames;
  };
  SharedShapeResult out;
  // The start: the frames' mean betas or one frame's own, whichever the batch objective prefers.
  std::vector<Eigen::VectorXd> candidates(1, Eigen::VectorXd::Zero(nb));
  for (const BodyParams& b : *bodies) candidates[0] += b.betas.head(nb) / frames;
  if (frames > 1)
    for (const BodyParams& b : *bodies) candidates.push_back(b.betas.head(nb));
  for (Eigen::VectorXd& c : candidates) c = known.Apply(c);
  Eigen::VectorXd betas;
  double best = std::numeric_limits<double>::infinity();
  for (const Eigen::VectorXd& c : candidates) {
    const double o = objective(c);
    out.evaluations += frames;
    if (o < best) {
      best = o;
      betas = c;
    }
  }
  if (failed) return absl::InternalError("shared shape: an evaluation failed");
  for (BodyParams& b : *bodies) b.betas = betas;
  out.start_objective = best;

  const std::vector<int> free = [&] {
    std::vector<int> v(nb);
    for (int i = 0; i < nb; ++i) v[i] = i;
    return v;
  }();
  // The shape's steps start at 0.25σ and halve 4 times, up to 3 sweeps each: the frames' own
  // betas can be a σ or more from the shape they share, and a step of the shape is cheap beside a
  // step of every pose (12 betas against ~40 pose dimensions per frame).
  const Eigen::VectorXd steps = Eigen::VectorXd::Constant(nb, 0.25 * options.refine_step_scale);
  const Eigen::VectorXd lower = Eigen::VectorXd::Constant(nb, -3), upper = -lower;
  const int sweeps = std::max(1, options.refine_sweeps);
  const int shape_sweeps = std::max(3, options.refine_sweeps);
  for (int round = 0; round < rounds && !out.stopped; ++round) {
    const double before = best;
    // (1) The shape, every body held.
    RefineResult rr = PatternSearch(objective, betas, best, free, steps, lower, upper, shape_sweeps,
                                    5, options.search.threads,
                                    std::numeric_limits<double>::infinity(), out_of_time, team);
    if (failed) return absl::InternalError("shared shape: an evaluation failed");
    out.evaluations += rr.evaluations * frames;
    out.stopped = rr.stopped;
    betas = known.Apply(rr.x);
    for (BodyParams& b : *bodies) b.betas = betas;
    // (2) Each frame's pose, the shape held.
    for (int f = 0; f < frames && !out.stopped; ++f) {
      BodyFitOptions o = options;
      o.refine_only = true;
      o.fix_betas = true;
      o.refine_sweeps = sweeps;
      FitControl c = control;
      c.team = team;
      c.time_budget_s = TimeLeft(budget, t0);
      // A refinement moves every dimension alike: it needs no anatomy.
      SCAPE_ASSIGN_OR_RETURN(BodyFitResult fit, FitBody(*evaluators[f], SkeletonAnatomy(), o,
                                                        &(*bodies)[f], Eigen::Vector3d::Zero(), c));
      out.evaluations += fit.evaluations;
      out.stopped = fit.stopped;
      (*bodies)[f] = fit.params;
      (*bodies)[f].betas = betas;
    }
    best = objective(betas);
    out.evaluations += frames;
    if (failed) return absl::InternalError("shared shape: an evaluation failed");
    CoreLog().debug("shared shape over {} frames: round {} takes the objective from {:.6f} to {:.6f}",
                  frames, round + 1, before, best);
    if (!(best < before)) break;
    ++out.rounds;
  }
  out.betas = betas;
  out.objective = best;
  out.costs.resize(frames);
  out.per_view.resize(frames);
  for (int f = 0; f < frames; ++f) {
    SCAPE_ASSIGN_OR_RETURN(out.costs[f],
                           evaluators[f]->Evaluate((*bodies)[f], {0, false}, &out.per_view[f]));
  }
  return out;
}

}  // namespace scape
