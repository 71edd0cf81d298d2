#pragma once
// Registering a model to a mesh in its own vertex correspondence: the body parameters whose
// synthesized vertices lie nearest the mesh's, min_x Σ_v ‖V_v(x) − T_v‖², by Levenberg–Marquardt
// on forward-difference Jacobians, inside the fitter's space (joint limits, betas within ±3σ).
// The mesh is typically a generator's truth for a subject the model never learned from. Its
// registration is the best any silhouette fit can do with that model and that many betas (the
// model's floor on the 3D accuracy figures), and its silhouette cost tells a search that missed
// the best body (the registration costs less than the fit) from a cost that prefers another one
// (it costs more). Seed: scape-shape-and-pose-from-images §3 (the model's parameters) and §6 (its
// accuracy against truth meshes); the fit there is to images, this one is to 3D.
#include <cstdint>

#include "absl/status/statusor.h"
#include "core/body/synthesizer.h"
#include "core/util/fork_join_team.h"

namespace scape {

struct MeshRegistrationOptions {
  int betas = 6;        // shape coefficients registered (the model's first ones), >= 0
  int iterations = 40;  // Levenberg–Marquardt iterations at most, >= 1
  int threads = 1;      // threads computing the Jacobian's columns, >= 1
  // Stops when an accepted step lowers the RMS vertex distance by less than this, metres.
  double tolerance_m = 1e-6;
  absl::Status Validate() const;
};

struct MeshRegistrationResult {
  BodyParams params;  // betas has `options.betas` entries
  double rms_m = 0;   // root mean square vertex distance at the answer
  double mean_m = 0;  // mean vertex distance at the answer
  double start_rms_m = 0;
  int iterations = 0;
  int64_t syntheses = 0;
};

// Registers `synthesizer`'s model to `target` (#V by 3, the model's vertex order), starting from
// `start` (its pose must have the skeleton's DOF count; its betas may be shorter than
// options.betas). Runs the Jacobian on `pool` when given (>= options.threads threads). Errors:
// bad options, a target of another size or with non-finite entries, a bad start.
absl::StatusOr<MeshRegistrationResult> RegisterToMesh(const Synthesizer& synthesizer,
                                                      const Vertices& target,
                                                      const BodyParams& start,
                                                      const MeshRegistrationOptions& options,
                                                      ForkJoinTeam* pool = nullptr);

}  // namespace scape
