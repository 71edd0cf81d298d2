#pragma once

#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "absl/status/status.h"
#include "core/geometry/mesh.h"
#include "core/geometry/rigid3.h"

namespace scape {

// The rigid motion (a proper rotation and a translation) that best maps the rows of `from` onto
// the rows of `to` in least squares (Kabsch: the SVD of the centred cross-covariance). Both #P by 3
// with the same #P >= 1.
Rigid3d RigidAlignment(const Vertices& from, const Vertices& to);
// The rows of `v` moved by `b_from_a` (#P by 3).
Vertices Transformed(const Rigid3d& b_from_a, const Vertices& v);
// `from` moved by RigidAlignment(from, to): onto `to` as well as a rigid motion takes it.
Vertices AlignedOnto(const Vertices& from, const Vertices& to);

// Undirected edges, one row per edge (#E by 2, first index < second), sorted lexicographically.
Eigen::Matrix<int, Eigen::Dynamic, 2, Eigen::RowMajor> UniqueEdges(const Faces& faces);

// For each of the `num_vertices` vertices, its neighbours along edges, sorted ascending.
// An undirected edge with the faces on either side of it (f1 = −1 on a boundary edge; on a
// non-manifold edge, the first two faces).
struct EdgeFaces {
  int v0 = 0, v1 = 0;  // v0 < v1
  int f0 = 0, f1 = -1;
};
// Every edge of the mesh once, ordered by (v0, v1).
std::vector<EdgeFaces> EdgesWithFaces(const Faces& faces);

std::vector<std::vector<int>> VertexAdjacency(const Faces& faces, int num_vertices);
// Per vertex, the faces that hold it, ascending.
std::vector<std::vector<int>> VertexFaces(const Faces& faces, int num_vertices);

// Per-face unit normals (#F by 3), counter-clockwise winding points outward. Degenerate faces get
// 0.
Vertices FaceNormals(const TriMesh& mesh);

// Per-vertex unit normals (#V by 3): the area-weighted mean of the incident faces' normals.
Vertices VertexNormals(const TriMesh& mesh);

// Total surface area (m²) and signed enclosed volume (m³, positive for outward winding).
double SurfaceArea(const TriMesh& mesh);
double SignedVolume(const TriMesh& mesh);

// Combinatorial graph Laplacian L = D − A (#V by #V): L(i,i) = degree, L(i,j) = −1 for edges.
// Laplacian coordinates of the seeds are δ = D⁻¹·L·V (vertex minus the mean of its neighbours).
Eigen::SparseMatrix<double> CombinatorialLaplacian(const Faces& faces, int num_vertices);

// Connected parts over edges: per-vertex label in [0, count), labels in order of the lowest vertex.
struct Components {
  std::vector<int> label;
  int count = 0;
};
Components ConnectedComponents(const Faces& faces, int num_vertices);

// V − E + F: 2 for a closed surface of a sphere's topology, 0 for a torus, 2 − 2g for genus g.
int EulerCharacteristic(const Faces& faces, int num_vertices);
inline int EulerCharacteristic(const TriMesh& mesh) {
  return EulerCharacteristic(mesh.faces, mesh.NumVertices());
}

// Checks that the mesh is a closed, consistently oriented 2-manifold: every edge borders exactly
// two faces that traverse it in opposite directions, and no vertex is used by a fan that is not a
// disk. The error names the first offending edge or vertex.
absl::Status CheckClosedManifold(const TriMesh& mesh);

}  // namespace scape
