#pragma once

// Geodesic distances on triangle meshes by fast marching (Kimmel & Sethian 1998, the seed
// posture-invariant-shape-analysis §3.2's reference [21]), and the mean geodesic distance between
// vertices that the seed takes as a mesh's scale.
//
// The march fixes vertices in order of distance from the source. A vertex is updated from each
// face it shares with two fixed vertices A and B by the point source that explains both: the
// triangle unfolded into the plane, the source S on the far side of AB with |SA| = d_A and
// |SB| = d_B, and d_C = |SC| when the segment SC crosses AB (else the better of d_A + |AC| and
// d_B + |BC|); and along each edge from a fixed neighbour. On a flat mesh without obtuse triangles
// this is exact for a vertex source (an obtuse triangle can fix a vertex before the face that would
// shorten its distance); on curved meshes the error shrinks with the edge length (measured on
// spheres in the tests).

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace scape {

// Distance from `source` to every vertex (#V entries, metres; +inf where the source's component
// does not reach). InvalidArgument for a source outside the mesh.
absl::StatusOr<std::vector<double>> GeodesicDistances(const TriMesh& mesh, int source);

// The mean geodesic distance between two distinct vertices of a connected mesh, from `sources`
// vertices drawn without replacement (all of them when sources >= #V: exact up to the march's
// error), each averaging its distance to every other vertex.
struct MeanGeodesic {
  double mean = 0;            // metres
  double standard_error = 0;  // of the mean over the sources (0 when every vertex is one)
  int sources = 0;
};
// InvalidArgument for sources < 1, fewer than two vertices, or a vertex the sources do not reach
// (a mesh of several components).
absl::StatusOr<MeanGeodesic> MeanGeodesicDistance(const TriMesh& mesh, int sources,
                                                  uint64_t seed = 1);

}  // namespace scape
