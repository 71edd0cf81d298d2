#pragma once

#include <functional>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace scape {

// Polygonizes the zero level set of `field` (negative inside, positive outside; metres in, any
// unit out) sampled on a regular grid of cubes of side `cell_size` (metres) covering `box`: grid
// point (i, j, k) lies at box.min() + cell_size·(i, j, k), and the grid extends to the first point
// at or past box.max() on each axis.
//
// Marching tetrahedra: each cube is cut into the 6 tetrahedra of the Freudenthal (Kuhn) split
// along its (0,0,0)–(1,1,1) diagonal, which is the same in every cube, so that the output is a
// closed, consistently oriented 2-manifold whenever the field is positive on the grid boundary.
// The field is evaluated once per grid point (8 bytes per point are kept). An output vertex lies
// on a grid edge whose ends have opposite signs (values < 0 count as inside, values >= 0 — zero
// included — as outside), shared by every tetrahedron using that edge, at the linear interpolation
// of the two values with the parameter clamped to [1e-3, 1 − 1e-3] of the edge: no two vertices
// coincide and no triangle has zero area (triangles may still be thin; see IsotropicRemesh).
// Faces are counter-clockwise seen from outside (outward normals, positive SignedVolume).
//
// Errors (InvalidArgument): `cell_size` not positive and finite, `box` empty or not finite, more
// than 2^26 (64M) cells, the field not finite at a grid point, the field negative or zero at a
// point of the grid boundary (the message gives the point), and no surface crossing the grid.
absl::StatusOr<TriMesh> PolygonizeImplicit(
    const std::function<double(const Eigen::Vector3d&)>& field, const Eigen::AlignedBox3d& box,
    double cell_size);

}  // namespace scape
