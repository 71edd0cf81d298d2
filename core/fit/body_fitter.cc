#include "core/fit/body_fitter.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/fit/kinematic_jumps.h"
#include "core/util/fork_join_team.h"
#include "core/util/log.h"
#include "core/util/status_macros.h"

namespace scape {

Eigen::VectorXd ParameterLayout::ToVector(const BodyParams& p) const {
  Eigen::VectorXd x = Eigen::VectorXd::Zero(Size());
  x.segment<3>(0) = p.transl;
  x.segment<3>(3) = p.global_orient;
  if (p.body_pose.size() == num_dofs) x.segment(6, num_dofs) = p.body_pose;
  for (int b = 0; b < std::min<int>(num_betas, static_cast<int>(p.betas.size())); ++b)
    x[6 + num_dofs + b] = p.betas[b];
  return x;
}

BodyParams ParameterLayout::FromVector(const Eigen::VectorXd& x) const {
  BodyParams p;
  p.transl = x.segment<3>(0);
  p.global_orient = x.segment<3>(3);
  p.body_pose = x.segment(6, num_dofs);
  p.betas = x.segment(6 + num_dofs, num_betas);
  return p;
}

void ParameterLayout::Bounds(const Skeleton& skeleton, Eigen::VectorXd* lower,
                             Eigen::VectorXd* upper) const {
  *lower = Eigen::VectorXd::Constant(Size(), -std::numeric_limits<double>::infinity());
  *upper = -*lower;
  for (int j = 1; j < skeleton.NumJoints(); ++j) {
    for (size_t k = 0; k < skeleton.joint(j).dofs.size(); ++k) {
      const int i = 6 + skeleton.DofOffset(j) + static_cast<int>(k);
      (*lower)[i] = skeleton.joint(j).dofs[k].min_angle;
      (*upper)[i] = skeleton.joint(j).dofs[k].max_angle;
    }
  }
  lower->tail(num_betas).setConstant(-3);
  upper->tail(num_betas).setConstant(3);
}

absl::Status BodyFitOptions::Validate() const {
  SCAPE_RETURN_IF_ERROR(search.Validate());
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
    const Eigen::Vector3d d = (c.R.transpose() * c.K.inverse() * pixel).normalized();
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

}  // namespace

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
  const Skeleton& skel = model.skeleton;
  ParameterLayout layout{skel.NumPoseDofs(), std::min(options.betas, model.NumBetas())};
  const int d = layout.Size(), nd = layout.num_dofs, nb = layout.num_betas;
  if (options.initial_pose.size() != 0 && options.initial_pose.size() != nd)
    return absl::InvalidArgumentError(absl::StrCat("BodyFitOptions.initial_pose has ",
                                                   options.initial_pose.size(),
                                                   " entries, the skeleton has ", nd, " DOFs"));
  if (options.beta_prior_mean.size() != 0 && options.beta_prior_mean.size() < nb)
    return absl::InvalidArgumentError(absl::StrCat("BodyFitOptions.beta_prior_mean has ",
                                                   options.beta_prior_mean.size(),
                                                   " entries, the fit searches ", nb, " betas"));
  const Eigen::VectorXd beta_mean = options.beta_prior_mean.size() == 0
                                        ? Eigen::VectorXd::Zero(nb)
                                        : Eigen::VectorXd(options.beta_prior_mean.head(nb));
  const bool motion_prior = options.motion_prior_mean.size() != 0;
  if (motion_prior && options.motion_prior_mean.size() != nd)
    return absl::InvalidArgumentError(absl::StrCat("BodyFitOptions.motion_prior_mean has ",
                                                   options.motion_prior_mean.size(),
                                                   " entries, the skeleton has ", nd, " DOFs"));
  SCAPE_RETURN_IF_ERROR(CheckAnatomy(anatomy, skel));

  // The space: joint limits, ±3σ betas, a metre around the start, any heading.
  Eigen::VectorXd lower, upper;
  layout.Bounds(skel, &lower, &upper);
  Eigen::VectorXd mean, stddev(d);
  if (start != nullptr) {
    mean = layout.ToVector(*start);
    stddev.segment<3>(0).setConstant(0.3 * options.position_stddev);
    stddev.segment<3>(3).setConstant(0.1);
    stddev.segment(6, nd).setConstant(0.3 * options.pose_stddev);
    stddev.segment(6 + nd, nb).setConstant(0.3 * options.beta_stddev);
  } else {
    BodyParams p;
    p.transl = centre - skel.joint(0).rest_position;
    p.betas = beta_mean;
    if (options.initial_pose.size() == nd) p.body_pose = options.initial_pose;
    mean = layout.ToVector(p);
    stddev.segment<3>(0).setConstant(options.position_stddev);
    stddev.segment<3>(3) << 0.05, 0.05, 1.5;  // heading searched
    stddev.segment(6, nd).setConstant(options.pose_stddev);
    stddev.segment(6 + nd, nb).setConstant(options.beta_stddev);
  }
  lower.segment<3>(0) = mean.segment<3>(0).array() - 1.0;
  upper.segment<3>(0) = mean.segment<3>(0).array() + 1.0;
  mean = mean.cwiseMax(lower).cwiseMin(upper);

  // Which dimensions each stage may move: the root, the spine and the head (the joints of no limb
  // chain) and the shape, with the stride (anatomy.stride_dofs) when asked; the limbs; the shape is
  // never free when fixed.
  const std::vector<std::vector<int>> limb_joints = LimbChains(skel, anatomy);
  std::vector<char> in_limb(skel.NumJoints(), 0);
  for (const std::vector<int>& joints : limb_joints)
    for (const int j : joints) in_limb[j] = 1;
  std::vector<char> is_torso(d, 0), is_beta(d, 0), is_stride(d, 0);
  for (int i = 0; i < 6; ++i) is_torso[i] = 1;
  for (int j = 1; j < skel.NumJoints(); ++j)
    for (size_t k = 0; k < skel.joint(j).dofs.size(); ++k)
      is_torso[6 + skel.DofOffset(j) + k] = in_limb[j] ? 0 : 1;
  for (const int dof : anatomy.stride_dofs) is_stride[6 + dof] = 1;
  for (int b = 0; b < nb; ++b) is_beta[6 + nd + b] = 1;
  // The limb chains (partitioned sampling searches each on its own with the rest held).
  std::vector<std::vector<int>> chains;
  for (const std::vector<int>& joints : limb_joints) {
    chains.emplace_back();
    for (const int j : joints)
      for (size_t k = 0; k < skel.joint(j).dofs.size(); ++k)
        chains.back().push_back(6 + skel.DofOffset(j) + static_cast<int>(k));
  }
  enum class Free { kTorso, kLimbs, kAll };
  // `stride`: the torso stage searches each hip's flexion too.
  const auto free_dims = [&](Free f, bool stride = false) {
    std::vector<int> dims;
    for (int i = 0; i < d; ++i) {
      if (is_beta[i] && options.fix_betas) continue;
      const bool torso = is_torso[i] || is_beta[i];
      if (f == Free::kAll || (f == Free::kTorso) == torso ||
          (f == Free::kTorso && stride && is_stride[i]))
        dims.push_back(i);
    }
    return dims;
  };

  const double s2 = options.pose_prior_stddev * options.pose_prior_stddev;
  const double b2 = options.beta_prior_stddev * options.beta_prior_stddev;
  const double m2 = options.motion_prior_stddev * options.motion_prior_stddev;
  const auto prior = [&](const Eigen::VectorXd& x) {
    double p = 0.5 * x.segment(6, nd).squaredNorm() / s2 +
               0.5 * (x.segment(6 + nd, nb) - beta_mean).squaredNorm() / b2;
    if (motion_prior) p += 0.5 * (x.segment(6, nd) - options.motion_prior_mean).squaredNorm() / m2;
    return options.prior_weight * p;
  };
  const double budget = TimeBudget(options, control);
  const auto out_of_time = [&] { return OutOfTime(control, budget, t0); };

  // Coarse to fine: three chained searches; in hierarchical mode over torso, limbs, then all.
  const int layers = options.search.layers;
  const int coarse = static_cast<int>(std::lround(options.coarse_fraction * layers));
  const int medium = static_cast<int>(std::lround(options.medium_fraction * layers)) - coarse;
  const int fine = layers - coarse - medium;
  const bool have_lod = evaluator.low_detail() != nullptr;
  const int top = evaluator.NumLevels() - 1;
  struct Stage {
    const char* name;
    int layers;
    EvaluationLevel level;
    Free free;
  };
  const bool h = options.hierarchical;
  const Stage stages[] = {
      {"coarse", coarse, {std::min(2, top), have_lod}, h ? Free::kTorso : Free::kAll},
      {"medium", medium, {std::min(1, top), have_lod}, h ? Free::kLimbs : Free::kAll},
      {"fine", fine, {0, false}, Free::kAll}};
  BodyFitResult fit;
  Eigen::VectorXd current = mean;
  uint64_t seed = options.search.seed;
  int layers_done = 0;
  std::atomic<bool> failed{false};
  const auto make_cost = [&](const EvaluationLevel& level, const std::vector<int>& dims) {
    return [&, level, dims](const Eigen::VectorXd& sub) {
      Eigen::VectorXd x = current;
      for (size_t k = 0; k < dims.size(); ++k) x[dims[k]] = sub[k];
      auto c = evaluator.Evaluate(layout.FromVector(x), level);
      if (!c.ok()) {
        failed = true;
        return 1e9;
      }
      return *c + prior(x);
    };
  };
  // One stage of the search for one branch (a state of the chained searches): its free
  // dimensions start at the branch's values and spread; `heading` > 0 recentres the heading.
  struct Branch {
    Eigen::VectorXd current, stddev;
    double cost = 0;
    bool stopped = false;
    bool stride = false;  // a cold start's hypothesis whose first stage searched the stride
  };
  // The `n` lowest-cost branches, in order (ties keep their order).
  const auto keep_best = [](std::vector<Branch>* v, size_t n) {
    std::stable_sort(v->begin(), v->end(),
                     [](const Branch& x, const Branch& y) { return x.cost < y.cost; });
    v->resize(std::min(v->size(), n));
  };
  const auto run_stage = [&](const Stage& stage, int stage_layers, const std::vector<int>& dims,
                             double heading_offset, double heading_sd, int particles,
                             Branch* branch) -> absl::Status {
    const int n = static_cast<int>(dims.size());
    current = branch->current;  // the cost reads the held dimensions from here
    SearchSpace space;
    space.lower.resize(n);
    space.upper.resize(n);
    space.mean.resize(n);
    space.stddev.resize(n);
    for (int k = 0; k < n; ++k) {
      space.lower[k] = lower[dims[k]];
      space.upper[k] = upper[dims[k]];
      space.mean[k] = branch->current[dims[k]];
      space.stddev[k] = std::max(branch->stddev[dims[k]], 1e-4);
      if (dims[k] == 5 && heading_sd > 0) {
        space.mean[k] += heading_offset;
        space.stddev[k] = std::min(space.stddev[k], heading_sd);
      }
    }
    AnnealedSearchOptions so = options.search;
    so.layers = stage_layers;
    so.particles = particles;
    so.seed = seed++;
    so.time_budget_s = TimeLeft(budget, t0);
    if (control.progress) {
      so.on_layer = [&, name = stage.name](int, const SearchLayer& info, int64_t evaluations) {
        FitProgress p;
        p.frame = control.frame;
        p.stage = name;
        p.layer = ++layers_done;
        p.layers = layers;
        p.best_cost = info.best_cost;
        p.evaluations = fit.evaluations + evaluations;
        control.progress(p);
      };
    }
    SCAPE_ASSIGN_OR_RETURN(SearchResult r, AnnealedSearch(make_cost(stage.level, dims), space, so,
                                                          control.cancel, team));
    if (failed) return absl::InternalError("fit: an evaluation failed");
    fit.evaluations += r.evaluations;
    for (int k = 0; k < n; ++k) {
      branch->current[dims[k]] = r.best[k];
      branch->stddev[dims[k]] = r.stddev[k];
    }
    branch->cost = r.best_cost;
    branch->stopped = r.stopped;
    return absl::OkStatus();
  };

  std::vector<Branch> branches(1);
  branches[0].current = mean;
  branches[0].stddev = stddev;
  // Whether a limb stage follows the heading hypotheses (hierarchical, with limbs to search).
  const bool rank_after_limbs = h && chains.size() > 1 && medium > 0;
  int carried = 0;  // layers of a stage with nothing to search go to the next one
  int headings_tried = 1;  // heading hypotheses of a cold start's first stage
  bool first_stage = true;
  for (const Stage& stage : stages) {
    if (options.refine_only) break;
    const std::vector<int> dims = free_dims(stage.free);
    if (stage.layers + carried <= 0) continue;
    if (dims.empty()) {
      carried += stage.layers;
      continue;
    }
    const int stage_layers = stage.layers + carried;
    carried = 0;
    const bool heading_free = std::find(dims.begin(), dims.end(), 5) != dims.end();
    if (start == nullptr && first_stage && heading_free && options.headings > 1) {
      // A cold start's first stage runs once per heading hypothesis, and the best
      // `heading_branches` go on through the later stages: a body seen from behind casts nearly
      // the silhouettes of one seen from the front, and the torso alone cannot tell them apart.
      std::vector<Branch> out;
      // With a limb stage to rank them, each heading runs twice: with the legs held at the start
      // pose and with the stride searched beside the torso (see BodyFitOptions::headings).
      const int legs = rank_after_limbs ? 2 : 1;
      const std::vector<int> stride_dims = free_dims(stage.free, true);
      for (int hyp = 0; hyp < options.headings && (out.empty() || !out.back().stopped); ++hyp) {
        const double offset = 2 * std::numbers::pi * hyp / options.headings;
        for (int stride = 0; stride < legs; ++stride) {
          Branch b = branches[0];
          b.stride = stride;
          SCAPE_RETURN_IF_ERROR(run_stage(stage, stage_layers, stride ? stride_dims : dims, offset,
                                          std::numbers::pi / options.headings,
                                          options.search.particles, &b));
          CoreLog().debug(
              "frame {}: heading hypothesis {:.2f} rad{} ends its first stage at "
              "heading {:.3f}, cost {:.5f}",
              control.frame, offset, stride ? " (stride)" : "", b.current[5], b.cost);
          out.push_back(std::move(b));
          if (out.back().stopped) break;
        }
      }
      // With limbs to search, every hypothesis goes on through the limb stage and the ranking
      // waits for it: the arms held at the start pose still turn the torso away, and the stride
      // hypothesis always wins a first stage that searches more.
      headings_tried = static_cast<int>(out.size()) / legs;
      const size_t ranked = rank_after_limbs ? out.size() : options.heading_branches;
      keep_best(&out, ranked);
      branches = std::move(out);
    } else if (stage.free == Free::kLimbs && chains.size() > 1) {
      // One limb at a time, each with half the particles (its space is a quarter of the limbs'),
      // shared among a cold start's headings as if there were `heading_branches` (a heading's
      // stride hypothesis gets as many as the one with its legs held).
      int particles = std::max(8, options.search.particles / 2);
      const size_t keep = options.heading_branches;  // >= 1 (Validate)
      if (headings_tried > static_cast<int>(keep))
        particles = std::max(8, particles * static_cast<int>(keep) / headings_tried);
      for (Branch& b : branches) {
        for (const std::vector<int>& chain : chains) {
          SCAPE_RETURN_IF_ERROR(run_stage(stage, stage_layers, chain, 0, 0, particles, &b));
          if (b.stopped) break;
        }
        if (b.stopped) break;
      }
      if (branches.size() > keep) {
        for (const Branch& b : branches)
          CoreLog().debug(
              "frame {}: a heading branch at {:.3f} rad{} ends the limb stage at cost "
              "{:.5f}",
              control.frame, b.current[5], b.stride ? " (stride)" : "", b.cost);
        keep_best(&branches, keep);
      }
    } else {
      for (Branch& b : branches)
        SCAPE_RETURN_IF_ERROR(
            run_stage(stage, stage_layers, dims, 0, 0, options.search.particles, &b));
    }
    first_stage = false;
    bool stopped = false;
    for (const Branch& b : branches) stopped = stopped || b.stopped;
    if (stopped) {
      fit.stopped = true;
      break;
    }
  }
  // The best branch at full detail; the others are reported as alternatives.
  std::vector<std::pair<double, int>> ranked;
  for (size_t i = 0; i < branches.size(); ++i) {
    current = branches[i].current;
    ranked.emplace_back(make_cost({0, false}, {})(Eigen::VectorXd()), static_cast<int>(i));
  }
  std::stable_sort(ranked.begin(), ranked.end());
  for (size_t i = 1; i < ranked.size(); ++i)
    fit.alternatives.push_back(layout.FromVector(branches[ranked[i].second].current));
  current = branches[ranked[0].second].current;
  if (start != nullptr) {
    // Never worse than the starting body (the coarse stages judge at low resolution).
    const Eigen::VectorXd s = layout.ToVector(*start).cwiseMax(lower).cwiseMin(upper);
    Eigen::VectorXd keep = current;
    current = s;
    const double cs = make_cost({0, false}, {})(Eigen::VectorXd());
    current = keep;
    const double cc = make_cost({0, false}, {})(Eigen::VectorXd());
    if (cs < cc) current = s;
  }
  fit.search_cost = make_cost({0, false}, {})(Eigen::VectorXd());
  fit.objective = fit.search_cost;
  if (options.refine_sweeps > 0 && !fit.stopped) {
    std::vector<int> dims = free_dims(Free::kAll);
    Eigen::VectorXd steps(d);
    steps.segment<3>(0).setConstant(0.01);
    steps.segment(3, 3 + nd).setConstant(0.05);
    steps.segment(6 + nd, nb).setConstant(0.1);
    steps *= options.refine_step_scale;
    const std::vector<int> all_dims = [&] {
      std::vector<int> v(d);
      for (int i = 0; i < d; ++i) v[i] = i;
      return v;
    }();
    // Refine in the full vector: the cost maps all dimensions.
    const Eigen::VectorXd base = current;
    const auto full_cost = make_cost({0, false}, all_dims);
    RefineResult rr = PatternSearch(full_cost, base, fit.search_cost, dims, steps, lower, upper,
                                    options.refine_sweeps, 4, options.search.threads,
                                    options.refine_give_up_above, out_of_time, team);
    if (failed) return absl::InternalError("fit: an evaluation failed");
    current = rr.x;
    fit.objective = rr.cost;
    fit.refine_evaluations = rr.evaluations;
    fit.evaluations += rr.evaluations;
    fit.stopped = rr.stopped;
    if (control.progress) {
      FitProgress p;
      p.frame = control.frame;
      p.stage = "refine";
      p.layer = layers_done;
      p.layers = layers;
      p.best_cost = rr.cost;
      p.evaluations = fit.evaluations;
      control.progress(p);
    }
  }
  fit.params = layout.FromVector(current);
  SCAPE_ASSIGN_OR_RETURN(fit.cost, evaluator.Evaluate(fit.params, {0, false}, &fit.per_view));
  fit.seconds = Seconds(t0);
  return fit;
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
      p.betas = betas;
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
    betas = rr.x;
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
