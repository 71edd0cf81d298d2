#include "core/analysis/local_coordinates.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/geometry/mesh_ops.h"

namespace scape {
namespace {

Eigen::Vector3d NormalSum(const LaplaceTopology& topology, const Vertices& x, int i) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const int f : topology.incident[i]) {
    const Eigen::Vector3d a = x.row(topology.faces(f, 0)), b = x.row(topology.faces(f, 1)),
                          c = x.row(topology.faces(f, 2));
    sum += (b - a).cross(c - a);
  }
  return sum;
}

}  // namespace

absl::StatusOr<LaplaceTopology> LaplaceTopology::Create(const Faces& faces, int num_vertices) {
  if (num_vertices <= 0) return absl::InvalidArgumentError("Laplace topology: no vertices");
  for (Eigen::Index f = 0; f < faces.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (faces(f, k) < 0 || faces(f, k) >= num_vertices)
        return absl::InvalidArgumentError(absl::StrCat("Laplace topology: face ", f,
                                                       " holds vertex ", faces(f, k),
                                                       ", outside [0, ", num_vertices, ")"));
  LaplaceTopology t;
  t.faces = faces;
  t.neighbours = VertexAdjacency(faces, num_vertices);
  t.incident = VertexFaces(faces, num_vertices);
  for (int i = 0; i < num_vertices; ++i)
    if (t.neighbours[i].empty())
      return absl::InvalidArgumentError(
          absl::StrCat("Laplace topology: vertex ", i, " is in no face"));
  return t;
}

std::vector<Eigen::Matrix3d> LocalFrames(const LaplaceTopology& topology,
                                         const Vertices& vertices) {
  const int n = topology.NumVertices();
  std::vector<Eigen::Matrix3d> frames(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d v = vertices.row(i);
    const Eigen::Vector3d first = vertices.row(topology.neighbours[i][0]);
    frames[i] = LocalFrame<double>(v, first, NormalSum(topology, vertices, i));
  }
  return frames;
}

Vertices LaplaceOffsets(const LaplaceTopology& topology, const Vertices& vertices) {
  const int n = topology.NumVertices();
  Vertices d(n, 3);
  for (int i = 0; i < n; ++i) {
    Eigen::RowVector3d mean = Eigen::RowVector3d::Zero();
    for (const int j : topology.neighbours[i]) mean += vertices.row(j);
    d.row(i) = mean / static_cast<double>(topology.neighbours[i].size()) - vertices.row(i);
  }
  return d;
}

absl::StatusOr<LocalOffsets> LocalCoordinates(const LaplaceTopology& topology,
                                              const Vertices& vertices) {
  const int n = topology.NumVertices();
  if (vertices.rows() != n)
    return absl::InvalidArgumentError(absl::StrCat("local coordinates: the mesh has ",
                                                   vertices.rows(), " vertices, the topology ", n));
  const std::vector<Eigen::Matrix3d> frames = LocalFrames(topology, vertices);
  const Vertices delta = LaplaceOffsets(topology, vertices);
  LocalOffsets omega(n, 3);
  for (int i = 0; i < n; ++i) {
    if (!frames[i].allFinite())
      return absl::InvalidArgumentError(
          absl::StrCat("local coordinates: vertex ", i, " has a degenerate frame"));
    omega.row(i) = (frames[i].transpose() * delta.row(i).transpose()).transpose();
  }
  return omega;
}

}  // namespace scape
