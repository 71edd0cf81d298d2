#pragma once
// Non-rigid registration of a source mesh onto a target surface (seed:
// kinematic-consensus-correspondence §3.1, Eq. 1–5, and the schedule of §3.2). The deformed source
// vertices X (#V by 3) minimize
//   E = α·ED + β·ES + γ·EM
//   ED = Σ_i w_i ‖x_i − c_i‖²            c_i the closest compatible target point of x_i (Eq. 2)
//   ES = Σ_i ‖L(X)_i − T_i·L(V)_i‖²      L(v) = v − mean of its neighbours (Eq. 3, 4)
//   EM = Σ_l ‖x_{z_l} − u_l‖²            markers: source vertex z_l onto target point u_l (Eq. 5)
// with T_i the rotation of vertex i's one ring from the source onto the current deformation. Each
// iteration fixes c and T, solves the sparse linear least squares in X (one Cholesky factorization,
// three right-hand sides), then re-estimates T by Procrustes on each one ring and c by closest
// points. The seed's schedule is one phase with α = 0, β = 1, γ = 10 (the markers pull, the
// Laplacian carries the rest along), then α = 0.5 … 100 in four geometric steps with β = γ = 1.
// Weights w_i are 1 for a match whose target normal lies within `max_normal_angle_deg` of the
// vertex normal, 0 otherwise, and 0 for outliers (farther than the larger of `outlier_floor_m` and
// `outlier_factor` times the median match distance) and, when `ignore_boundary`, for matches on
// the rims of the target's holes (§3.3: the registration ignores distances near the holes, and
// the Laplacian fills them with the source's shape). Optional per-vertex factors ω_i scale w_i
// (Eq. 6's impact factors). All three terms are squared lengths, so the weights do not depend on
// the unit.
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/register/surface_index.h"

namespace scape {

// A marker pair: source vertex index and the target point it belongs on (metres).
struct RegistrationMarker {
  int source_vertex = 0;
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
};

// One phase of the schedule: its weights and how many iterations it runs at most.
struct RegistrationStage {
  double alpha = 0;  // data term weight, >= 0
  double beta = 1;   // smoothness (Laplacian) weight, > 0
  double gamma = 1;  // marker weight, >= 0
  int iterations = 6;
};

struct NonrigidOptions {
  // The seed's schedule (§3.2) when empty.
  std::vector<RegistrationStage> stages;
  double max_normal_angle_deg = 90;  // compatible normals, (0, 180]
  double outlier_factor = 3;         // times the median match distance, > 0
  double outlier_floor_m = 0.01;     // never reject matches nearer than this, metres, > 0
  bool ignore_boundary = true;       // drop matches on the target's boundary edges
  // A stage ends early when no vertex moved more than this in an iteration, metres.
  double tolerance_m = 2e-4;
  int neighbours = 8;  // target vertices searched per closest-point query, in [1, 32]
  int threads = 1;     // threads for closest points and rotations, >= 1
  // Per-vertex impact factors ω_i in [0, 1] (#V), all 1 when empty.
  std::vector<double> vertex_weights;

  absl::Status Validate() const;
};

// The seed's schedule: α = 0, β = 1, γ = 10; then α = 0.5, 2.92, 17.1, 100 with β = γ = 1.
std::vector<RegistrationStage> SeedSchedule();

struct NonrigidResult {
  Vertices vertices;  // #V by 3, the deformed source
  // Per source vertex: distance to the target (closest point, any normal), metres.
  Eigen::VectorXd distance;
  // Per source vertex: 1 when its last closest-point match counted, 0 when rejected.
  std::vector<uint8_t> matched;
  double rms_m = 0;         // RMS of the matched vertices' distances, metres
  double marker_rms_m = 0;  // RMS marker residual, metres
  int iterations = 0;       // linear solves
  double seconds = 0;
};

// The linear solve of one registration: the source's Laplacian system with its markers, factored
// per step with the step's weights. Step() re-estimates each T_i from the current vertices, then
// solves E for X with the closest points `closest` (#V by 3) and their weights w_i·ω_i
// (`weight`, #V; both ignored when stage.alpha is 0, else InvalidArgument when of another size)
// held; it returns the largest vertex displacement (metres). Shared by RegisterNonrigid and the
// joint fit of several pairs.
class LaplacianDeformer {
 public:
  // Errors name a bad source (too small, a non-finite vertex, a face index out of range) or a bad
  // marker (vertex out of range, non-finite point).
  static absl::StatusOr<LaplacianDeformer> Create(const TriMesh& source,
                                                  const std::vector<RegistrationMarker>& markers,
                                                  int threads = 1);
  LaplacianDeformer(LaplacianDeformer&&) noexcept;
  LaplacianDeformer& operator=(LaplacianDeformer&&) noexcept;
  ~LaplacianDeformer();

  absl::StatusOr<double> Step(const RegistrationStage& stage, const Vertices& closest,
                              const Eigen::VectorXd& weight);
  const Vertices& vertices() const;  // the current deformation, #V by 3
  // Moves the current deformation to `x` (#V by 3; ignored when of another size).
  void SetVertices(const Vertices& x);
  const Faces& faces() const;        // the source's

 private:
  struct State;
  explicit LaplacianDeformer(std::unique_ptr<State> s);
  std::unique_ptr<State> s_;
};

// `source` (#V by 3) moved by the rigid motion that best maps its marker vertices onto their
// points (Kabsch), or unchanged with fewer than 3 markers (their indices must be in range).
Vertices MarkerAligned(const Vertices& source, const std::vector<RegistrationMarker>& markers);

// Registers `source` (a mesh with faces, finite vertices) onto `target`. The source first moves by
// MarkerAligned, so that the iterations, whose rotations T_i spread only one ring per step, are
// left the non-rigid part. Markers' source vertices
// must be in range and their points finite. With no markers the first stage (α = 0) only keeps
// the shape; give markers or start the source near the target. Errors name the bad option,
// marker or vertex.
absl::StatusOr<NonrigidResult> RegisterNonrigid(const TriMesh& source, const SurfaceIndex& target,
                                                const std::vector<RegistrationMarker>& markers,
                                                const NonrigidOptions& options = {});

}  // namespace scape
