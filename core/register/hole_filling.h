#pragma once

// Filling an incomplete scan's holes from the model (seed: kinematic-consensus-correspondence
// §3.3, Eq. 8–10). The model's template registered onto the scan (RegisterNonrigid, distances near
// the holes ignored) covers the holes with the template's own shape, carried along by the
// Laplacian: the template fill. Instead:
//   1. the template vertices the scan saw: matched, and within `observed_distance_m` of it; a
//      triangle is available when its three corners were seen;
//   2. the registration moved into the model's frame (the rigid motion that best maps its seen
//      vertices onto the model's mean body in the rest pose), and each part's rotation R_p there
//      (its seen vertices of the mean body aligned onto the registration's: the scan's posture
//      about the rest pose, e.g. arms held a little wider);
//   3. Eq. 8: the available triangles' shape deformations S_k, min Σ_{k available} Σ_j
//      ‖R_p[k] S_k q_{k,j} − v_{k,j}‖² + w_s Σ_{k1~k2} ‖S_k1 − S_k2‖² + w_I Σ_k ‖S_k − I‖², with
//      q_{k,j} the template's edges under the rest pose's Q_k (the posture is near rest) and
//      v_{k,j} the registration's (w_s relative to the mean squared edge, as the learner's; the
//      pull to I only steadies what no edge constrains);
//   4. Eq. 10: the shape coefficients β̂ whose D(β̂) = μ + U·diag σ·β̂ best reproduces Ŝ on the
//      available triangles, in the norm of the edges they make (the model's PCA norm), with a
//      small ridge on β̂;
//   5. the model's body of β̂ in the parts' rotations, aligned rigidly onto the seen vertices, gives
//   the
//      missing patches; at their rims it is moved onto the registration by the harmonic
//      interpolation of the seen neighbours' offsets along the body's normals (a seamless patch;
//      the offsets' tangential part is the registration sliding along the surface, which the
//      patch need not follow), while seen vertices keep the registration's positions.
// The scan must stand near the model's rest (standard) pose, as a shape-set scan does.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/body/synthesizer.h"
#include "core/register/nonrigid_registration.h"

namespace scape {

struct HoleFillOptions {
  // A template vertex counts as seen when matched and nearer the scan than this, metres, > 0.
  double observed_distance_m = 0.005;
  // Eq. 8's w_s, relative to the template's mean squared edge length, > 0; and the pull to I.
  double shape_smoothness = 0.05;
  double identity_pull = 1e-3;
  // Ridge on β̂ (Eq. 10) relative to the mean squared edge times the available triangles, >= 0.
  double beta_ridge = 1e-5;
  absl::Status Validate() const;
};

struct HoleFillResult {
  Vertices filled;                // #V by 3, the scan's frame: seen vertices, then the patches
  Vertices model_body;            // #V by 3, the model's body of `betas`, aligned (scan frame)
  Eigen::VectorXd betas;          // K, Eq. 10's β̂
  std::vector<uint8_t> observed;  // #V: 1 for a seen vertex
  int filled_vertices = 0;        // unseen vertices, the patches'
  int available_faces = 0;
};

// Fills the holes of `registered` (the synthesizer's model's template registered onto a scan).
// InvalidArgument names a registration of another size than the template, or one that saw too
// little of the scan (fewer than a tenth of the faces available).
absl::StatusOr<HoleFillResult> FillHoles(const Synthesizer& synthesizer,
                                         const NonrigidResult& registered,
                                         const HoleFillOptions& options = {});

}  // namespace scape
