#include "client/fit_flags.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/measure/shape_controls.h"

namespace scape {

void FitFlags::Add(CLI::App* c, FitFlagSet set) {
  const bool all = set == FitFlagSet::kAll;
  const auto option = [&](const std::string& name, auto& value, const std::string& help) {
    CLI::Option* o = c->add_option(name, value, help);
    if (all) o->capture_default_str();
    added_[name] = o;
  };
  if (all)
    option("--cost-a", cost_a, "weight of the body-outside-silhouette term of the cost, (0, 1)");
  option("--supersample", supersample,
         "full resolution renders hypotheses at this multiple of the camera's size: 1, 2 or 4");
  option("--particles", particles, "particles per layer, cold frames");
  option("--layers", layers, "annealing layers, cold frames");
  option("--track-particles", track_particles, "particles per layer, tracked frames");
  option("--track-layers", track_layers,
         "annealing layers, tracked frames (0: no particle search, only the local fits)");
  option("--threads", threads, "evaluating threads");
  option("--betas", betas, "shape coefficients searched");
  option("--refine-sweeps", refine_sweeps,
         "local refinement sweeps per step, cold frames (0: none)");
  option("--track-refine-sweeps", track_refine_sweeps,
         "local refinement sweeps per step, tracked frames (0: none)");
  option("--outline-iterations", outline_iterations,
         "Levenberg-Marquardt iterations of the fit on the outlines, cold frames (0: none)");
  option("--track-outline-iterations", track_outline_iterations,
         "Levenberg-Marquardt iterations of the fit on the outlines, tracked frames (0: none)");
  if (all)
    option("--jump-rounds", cold_jump_rounds,
           "rounds of kinematic jumps on a cold frame, each after one that lowered the cost");
  option("--cold-restarts", cold_restarts,
         "whole fits of a cold frame, each with its own seeds; the lowest cost wins");
  option("--shape-frames", shape_frames, "frames whose shapes make the sequence's shape");
  option("--shape-rounds", shape_rounds,
         "rounds of the shape fitted to those frames at once, shape then poses (0: the mean of "
         "the frames' own shapes)");
  option("--motion-prior", motion_prior,
         "standard deviation (radians) of a tracked frame's joint angles about its start's, the "
         "previous frame's or their prediction (0: no such prior)");
  option("--motion-prediction", motion_prediction,
         "a tracked frame after a tracked one starts from the previous body moved on by this "
         "fraction of its change from the frame before (position, root rotation, joint angles), "
         "in [0, 1] (0: the previous body)");
  if (all) {
    option("--headings", headings, "heading hypotheses of a cold start");
    option("--heading-branches", heading_branches, "heading hypotheses kept after the first stage");
    option("--prior-weight", prior_weight, "weight of the pose and shape prior");
  }
  added_["--plain"] = c->add_flag("--plain", plain,
                                  "search every parameter from the first layer (not hierarchical)");
  added_["--no-jumps"] =
      c->add_flag("--no-jumps", no_jumps,
                  "no kinematic jumps (each frame's body with arms or legs swapped and turned "
                  "about the up axis; on cold frames also with the root untwisted and turned by "
                  "pi)");
  option("--seed", seed, "search seed");
  option("--time-budget", time_budget_s, "seconds per frame (0: none)");
  option("--known", known,
         "measurements of the person the fit keeps, name=value,... (height, arm_length, "
         "leg_length, shoulder_width and girths in metres, weight in kg)");
}

absl::StatusOr<std::map<std::string, double>> FitFlags::KnownMeasurements() const {
  if (known.empty()) return std::map<std::string, double>();
  auto values = ParseControlValues(known);
  if (!values.ok())
    return absl::InvalidArgumentError(absl::StrCat("--known: ", values.status().message()));
  return values;
}

bool FitFlags::Given(const std::string& flag) const {
  const auto it = added_.find(flag);
  return it != added_.end() && it->second->count() > 0;
}

SequenceFitOptions FitFlags::Options() const {
  SequenceFitOptions o;
  o.cold.search.particles = particles;
  o.cold.search.layers = layers;
  o.track.search.particles = track_particles;
  if (track_layers > 0) o.track.search.layers = track_layers;
  o.track.refine_only = track_layers == 0;
  o.cold.contour.iterations = outline_iterations;
  o.track.contour.iterations = track_outline_iterations;
  for (BodyFitOptions* b : {&o.cold, &o.track}) {
    b->search.threads = threads;
    b->search.seed = seed;
    b->betas = betas;
    b->hierarchical = !plain;
    b->headings = headings;
    b->heading_branches = heading_branches;
    b->prior_weight = prior_weight;
  }
  o.cold.refine_sweeps = refine_sweeps;
  o.track.refine_sweeps = track_refine_sweeps;
  o.shape_frames = shape_frames;
  o.shape_rounds = shape_rounds;
  o.motion_prior_stddev = motion_prior;
  o.motion_prediction = motion_prediction;
  o.cold_jump_rounds = cold_jump_rounds;
  o.cold_restarts = cold_restarts;
  o.kinematic_jumps = !no_jumps;
  o.evaluator.cost.a = cost_a;
  o.evaluator.supersample = supersample;
  return o;
}

}  // namespace scape
