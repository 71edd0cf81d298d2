#pragma once

// The fit flags of `scape fit` and `scape bench fit` (tools/fit_command.cc) and of scape-client's
// fit, stream and job submit (client/client_main.cc): one definition of each flag, its help text
// and its default, which is the options structs' (SequenceFitOptions, BodyFitOptions) except for
// --threads (2). scape-client sends only the flags given (Given), with the values they bind.

#include <cstdint>
#include <map>
#include <string>

#include <CLI/CLI.hpp>

#include "absl/status/statusor.h"
#include "core/fit/sequence_fitter.h"

namespace scape {

// Which fit flags FitFlags::Add adds.
enum class FitFlagSet {
  // Those a fitting request of the service carries (scape-client): --supersample, --particles,
  // --layers, --track-particles, --track-layers, --threads, --betas, --refine-sweeps,
  // --track-refine-sweeps, --outline-iterations, --track-outline-iterations, --cold-restarts,
  // --shape-frames, --shape-rounds, --motion-prior, --motion-prediction, --plain, --no-jumps,
  // --seed, --time-budget, --known. A flag not given takes the daemon's default, so the help shows
  // none.
  kService,
  // Those and the offline tool's own: --cost-a, --jump-rounds, --headings, --heading-branches,
  // --prior-weight; the help shows each default.
  kAll,
};

// The flags' values, each initialized to its default; copyable (a copy keeps the original's
// record of the flags given).
struct FitFlags {
  double cost_a = SequenceFitOptions().evaluator.cost.a;
  int supersample = SequenceFitOptions().evaluator.supersample;
  int particles = SequenceFitOptions().cold.search.particles;
  int layers = SequenceFitOptions().cold.search.layers;
  int track_particles = SequenceFitOptions().track.search.particles;
  // 0: no particle search on tracked frames (refine_only), the default.
  int track_layers =
      SequenceFitOptions().track.refine_only ? 0 : SequenceFitOptions().track.search.layers;
  int outline_iterations = SequenceFitOptions().cold.contour.iterations;
  int track_outline_iterations = SequenceFitOptions().track.contour.iterations;
  int threads = 2;
  int betas = BodyFitOptions().betas;
  int refine_sweeps = SequenceFitOptions().cold.refine_sweeps;
  int track_refine_sweeps = SequenceFitOptions().track.refine_sweeps;
  int cold_jump_rounds = SequenceFitOptions().cold_jump_rounds;
  int cold_restarts = SequenceFitOptions().cold_restarts;
  int shape_frames = SequenceFitOptions().shape_frames;
  int shape_rounds = SequenceFitOptions().shape_rounds;
  double motion_prior = SequenceFitOptions().motion_prior_stddev;  // radians
  double motion_prediction = SequenceFitOptions().motion_prediction;
  int headings = BodyFitOptions().headings;
  int heading_branches = BodyFitOptions().heading_branches;
  double prior_weight = BodyFitOptions().prior_weight;
  bool plain = false;  // no hierarchical partition
  bool no_jumps = false;
  uint64_t seed = 1;
  double time_budget_s = 0;  // seconds per frame, 0: none
  // --known "height=1.82,weight=78": measurements of the person the fit keeps (the model's shape
  // controls, core/measure/shape_controls.h); empty: none.
  std::string known;

  // Adds the flags of `set` to `app`, bound to this object's fields (which must outlive parsing).
  void Add(CLI::App* app, FitFlagSet set);
  // After parsing: whether `flag` (e.g. "--particles") was on the command line.
  bool Given(const std::string& flag) const;
  // The options these values make: SequenceFitOptions's defaults with every field above but
  // time_budget_s applied (the one-value fields to the cold and the tracked frames' options
  // alike); the time budget is each frame's FitControl.
  SequenceFitOptions Options() const;
  // --known parsed (empty when not given); InvalidArgument names a malformed entry.
  absl::StatusOr<std::map<std::string, double>> KnownMeasurements() const;

 private:
  std::map<std::string, const CLI::Option*> added_;
};

}  // namespace scape
