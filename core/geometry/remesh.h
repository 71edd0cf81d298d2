#pragma once

#include <functional>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace scape {

// Options of IsotropicRemesh.
struct RemeshOptions {
  // Target edge length L (metres), > 0.
  double target_edge_length = 0.0;
  // Number of split / collapse / flip / smooth / project rounds, >= 1.
  int iterations = 10;
  // Tangential relaxation weight per iteration, in (0, 1]: 1 moves a vertex all the way to the
  // tangential projection of its one-ring's area-weighted centroid.
  double relaxation = 0.5;

  // Names the first invalid field.
  absl::Status Validate() const;
};

// Projects a point (metres) onto the surface being approximated, e.g. Newton steps onto an
// implicit function's zero set. Must return a finite point.
using SurfaceProjection = std::function<Eigen::Vector3d(const Eigen::Vector3d&)>;

// Isotropic remeshing (Botsch & Kobbelt 2004, "A remeshing approach to multiresolution modeling",
// §4) of a closed, consistently oriented manifold mesh to near-uniform, near-equilateral
// triangles of edge length L = options.target_edge_length. Each iteration
//   1. splits at the midpoint every edge longer than 4/3·L (repeatedly, until none is left),
//   2. collapses edges shorter than 4/5·L, one end into the other, when the collapse keeps the
//      mesh manifold (link condition, no vertex of valence < 3), creates no edge longer than
//      4/3·L and turns no face normal by more than 90°,
//   3. flips edges whose flip lowers Σ (valence − 6)² over the four vertices involved,
//   4. moves each vertex by options.relaxation times the tangent-plane component of the offset to
//      the area-weighted mean of its incident faces' centroids, and
//   5. projects every vertex with `project` (identity if null).
// A final pass flips edges towards the intrinsic Delaunay criterion (opposite angles summing to
// more than 180°) where this raises the smaller minimum angle and does not fold the surface.
// The result is closed, consistently oriented and manifold with the topology (Euler
// characteristic, components) of the input; unused vertices are dropped and indices compacted.
// Errors: invalid options; a mesh that is not a closed manifold (CheckClosedManifold's error),
// has out-of-range indices or non-finite vertices; an L so small that the output would exceed
// 2^24 faces, before or after any iteration (a diverging projection); a projection returning a
// non-finite point (InvalidArgument); an internal consistency failure (Internal).
absl::StatusOr<TriMesh> IsotropicRemesh(const TriMesh& mesh, const RemeshOptions& options,
                                        const SurfaceProjection& project = nullptr);

// Mesh quality summary. Edge lengths in metres, angles in degrees; a triangle's quality is its
// smallest angle. Valence is the number of edge neighbours of a vertex used by a face.
struct MeshQuality {
  double min_edge = 0;
  double mean_edge = 0;
  double max_edge = 0;
  // Minimum over all triangles, and mean, of each triangle's smallest angle.
  double min_angle_deg = 0;
  double mean_min_angle_deg = 0;
  // Fraction of triangles whose smallest angle is below 20° and 30°.
  double frac_below_20deg = 0;
  double frac_below_30deg = 0;
  // Fraction of (used) vertices with valence 5, 6 or 7.
  double frac_valence_5_to_7 = 0;
};

// Measures `mesh` (all zeros for a mesh without faces).
MeshQuality MeasureMeshQuality(const TriMesh& mesh);

}  // namespace scape
