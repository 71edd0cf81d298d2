#pragma once

// A database's two shape spaces and what the seed measures on them (seed:
// posture-invariant-shape-analysis §3.3, §4.2–§4.4):
//   - the feature rows of both spaces (ShapeFeatures): each mesh's local coordinates and scale,
//     and its vertices after generalized Procrustes analysis;
//   - how posture-invariant a space is (PostureSpreadRatio): the spread of one subject's weights
//     over its postures against the spread between subjects;
//   - how much a shape differs from another in posture (PostureChange): the rotation of each
//     part relative to its parent part;
//   - one shape from several meshes of one subject (SubjectShape: the mean of their local
//     coordinates, reconstructed in a standard posture), and a shape projected onto a space's
//     first components and reconstructed (ProjectOntoSpace, the dressed subject of §4.4);
//   - a classical multi-dimensional scaling of feature rows (ClassicalMds, the seed's Fig. 4).

#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/analysis/geodesic.h"
#include "core/analysis/local_coordinates.h"
#include "core/analysis/reconstruct.h"
#include "core/analysis/shape_space.h"
#include "core/geometry/mesh.h"

namespace scape {

// A posture-invariant feature row: [ω_1¹ ω_1² ω_1³ … ω_n³ s] (3n + 1 entries, metres).
Eigen::VectorXd LocalFeature(const LocalOffsets& omega, double scale);
// Its local coordinates (n by 3) and its scale (the last entry).
LocalOffsets FeatureOffsets(const Eigen::VectorXd& feature);
inline double FeatureScale(const Eigen::VectorXd& feature) { return feature[feature.size() - 1]; }

struct ShapeFeatures {
  Eigen::MatrixXd local;             // m × (3n + 1), LocalFeature rows
  Eigen::MatrixXd standard;          // m × 3n, x y z per vertex after Procrustes alignment
  std::vector<MeanGeodesic> scales;  // m, each mesh's mean geodesic distance
};

struct FeatureOptions {
  int scale_sources = 16;  // fast-marching sources of each scale's estimate, >= 1
  uint64_t seed = 1;
  int threads = 2;  // meshes measured at once, >= 1
};

// The features of meshes that share `topology`'s faces. InvalidArgument naming the mesh
// (names[i], or its index when names is empty) for fewer than 3 meshes, a vertex count other
// than the topology's, a non-finite vertex or a degenerate frame; and for faces that do not make
// a closed manifold (CheckClosedManifold's error).
absl::StatusOr<ShapeFeatures> ComputeShapeFeatures(const LaplaceTopology& topology,
                                                   const std::vector<Vertices>& meshes,
                                                   const std::vector<std::string>& names,
                                                   const FeatureOptions& options = {});

// Within- over between-subject variance of the first k normalized weights of `space`: rows of
// `features` belong to subjects subject[i] (each subject with at least two rows, at least two
// subjects). Within: the mean over all rows of the squared distance of a row's weights to its
// subject's mean weights; between: the mean squared distance of the subjects' mean weights to
// their mean. 0 when every subject's rows agree; large when the weights follow posture.
absl::StatusOr<double> PostureSpreadRatio(const ShapeSpace& space, const Eigen::MatrixXd& features,
                                          const std::vector<int>& subject, int k);

// The number of components whose compactness first reaches `fraction` (the curve's length + 1
// when none does).
int ComponentsFor(const QualityCurve& compactness, double fraction);

// Each part's rotation relative to its parent part between two meshes of one correspondence, in
// degrees: per part p with a parent (parent[p] >= 0), the angle of R_p · R_parent⁻¹, R the best
// rotation of the part's vertices (vertex_part) of `a` onto `b`. One entry per part; 0 for roots
// and where the part or its parent holds fewer than 3 vertices.
std::vector<double> PostureChangeDeg(const Vertices& a, const Vertices& b,
                                     const std::vector<int>& vertex_part,
                                     const std::vector<int>& parent);

// Each vertex's part: the part most of its faces belong to (face_part, #F entries).
std::vector<int> VertexParts(const Faces& faces, const std::vector<int>& face_part,
                             int num_vertices);

// One shape of a subject seen in several postures: the mean of the meshes' local coordinates and
// scales, reconstructed from `standard_posture` (the posture the answer takes on) and, with
// `rescale`, scaled to the mean scale (without, it keeps the size the start and the coordinates
// give it: for a start of the subject's own size, since the mean geodesic distance itself moves a
// little with the posture); and, when `each` is set, every mesh's own coordinates reconstructed
// the same way, for the spread of the shape over the meshes.
struct SubjectShape {
  Vertices vertices;           // #V by 3, the mean shape in the standard posture
  std::vector<Vertices> each;  // per mesh, when asked
  double scale = 0;            // the mean scale, metres
};
absl::StatusOr<SubjectShape> PostureInvariantShape(const LaplaceTopology& topology,
                                                   const std::vector<Vertices>& meshes,
                                                   const Vertices& standard_posture, bool each,
                                                   bool rescale,
                                                   const ReconstructOptions& options = {});

// A mesh's local coordinates and scale projected onto the first k components of a
// posture-invariant space, reconstructed from `start` (seed §4.4: the registered dressed scan
// itself). InvalidArgument when the space's dimension is not 3n + 1.
absl::StatusOr<Vertices> ProjectOntoSpace(const ShapeSpace& space, const LaplaceTopology& topology,
                                          const Vertices& mesh, int k, const Vertices& start,
                                          const ReconstructOptions& options = {});

// Classical multi-dimensional scaling of the rows of x (m × D, m >= 2) into `dims` coordinates
// (m × dims): the rows' Gram matrix after centring, its leading eigenvectors scaled by the square
// roots of their eigenvalues, so that Euclidean distances between output rows approximate those
// between input rows.
Eigen::MatrixXd ClassicalMds(const Eigen::MatrixXd& x, int dims = 2);

}  // namespace scape
