#pragma once

#include <Eigen/Core>

namespace scape {

// Vertex positions, one row per vertex (#V by 3), metres. Row-major so that a vertex is contiguous.
using Vertices = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
// Triangles, one row per face (#F by 3) of vertex indices, counter-clockwise seen from outside.
using Faces = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

// A triangle mesh: geometry (vertices) and connectivity (faces) kept side by side.
struct TriMesh {
  Vertices vertices;
  Faces faces;

  int NumVertices() const { return static_cast<int>(vertices.rows()); }
  int NumFaces() const { return static_cast<int>(faces.rows()); }
};

}  // namespace scape
