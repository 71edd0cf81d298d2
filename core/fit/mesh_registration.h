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
  // Stops when an accepted step lowers the RMS residual per vertex by less than this, metres (the
  // vertex distance; with target normals, the plane and weighted point terms together).
  double tolerance_m = 1e-6;
  // With target normals: the weight of the point-to-point residual beside the point-to-plane one,
  // in (0, 1] (a little keeps the body from sliding along flat regions).
  double point_weight = 0.3;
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
// options.betas). Runs the Jacobian on `pool` when given (>= options.threads threads). With
// `target_normals` (#V by 3, unit, or zero rows for no plane term) each vertex's residual is its
// distance to the target's tangent plane plus options.point_weight times its point-to-point
// offset (closest-point targets of a scan: the body may slide along the surface, which converges
// faster); the RMS and mean figures stay point to point. Errors: bad options, a target (or
// normals) of another size or with non-finite entries, a bad start.
absl::StatusOr<MeshRegistrationResult> RegisterToMesh(const Synthesizer& synthesizer,
                                                      const Vertices& target,
                                                      const BodyParams& start,
                                                      const MeshRegistrationOptions& options,
                                                      ForkJoinTeam* pool = nullptr,
                                                      const Vertices* target_normals = nullptr);

}  // namespace scape
