#pragma once

// A mesh from its local coordinates and scale (seed: posture-invariant-shape-analysis §3.4). The
// vertices v are sought that satisfy L·V = (ω_i¹ f1(v_i) + ω_i² f2(v_i) + ω_i³ f3(v_i))_i
// (core/analysis/local_coordinates.h), starting from a template mesh of the same family, whose
// posture the answer takes on:
//   1. the fixed point: `fixed_point_iterations` times, all at once, v_i ← ½ v_i + ½ d(v_i) with
//      d(v_i) = (1/deg i) Σ_{j ∈ N1(i)} v_j − Σ_k ω_i^k f_k(v_i), the frames from the current v;
//   2. quasi-Newton (L-BFGS, Ceres' gradient solver) on
//      E(V) = Σ_i ‖(1/deg i) Σ_{j ∈ N1(i)} v_j − v_i − Σ_k ω_i^k f_k(v_i)‖²   (metres²),
//      its gradient exact through the frames (forward-mode jets over each one-ring);
//   3. the answer scaled about its centroid to the wanted mean geodesic distance.
// The seed writes E's residual as v_i − mean − ωf, which contradicts its own L and d(v_i); this is
// the residual of its Eq. 1, L·V − ωf. E is invariant under rigid motions, so the answer is
// determined up to one; the template's posture picks it.

#include <cstdint>

#include "absl/status/statusor.h"
#include "core/analysis/local_coordinates.h"

namespace scape {

struct ReconstructOptions {
  int fixed_point_iterations = 50;  // >= 0
  int lbfgs_iterations = 500;       // >= 0 (0: none)
  // L-BFGS stops when a step lowers E by less than this fraction of it, > 0.
  double function_tolerance = 1e-12;
  // The scale: the wanted mean geodesic distance in metres (<= 0: the answer is not scaled), and
  // the march sources of its estimate (MeanGeodesicDistance).
  double scale = 0;
  int scale_sources = 64;
  uint64_t scale_seed = 1;
  // InvalidArgument naming the first field out of range.
  absl::Status Validate() const;
};

struct ReconstructResult {
  Vertices vertices;
  double start_energy = 0;        // E at the template, metres²
  double fixed_point_energy = 0;  // after the fixed point
  double energy = 0;              // after L-BFGS (before scaling)
  int lbfgs_iterations = 0;
  double scale_factor = 1;  // applied to the answer about its centroid
};

// E of `vertices` against the wanted local coordinates `omega` (both with the topology's #V rows).
double ReconstructionEnergy(const LaplaceTopology& topology, const LocalOffsets& omega,
                            const Vertices& vertices);

// InvalidArgument when the sizes disagree or the options are out of range; Internal when a frame
// degenerates on the way.
absl::StatusOr<ReconstructResult> Reconstruct(const LaplaceTopology& topology,
                                              const LocalOffsets& omega, const Vertices& start,
                                              const ReconstructOptions& options = {});

}  // namespace scape
