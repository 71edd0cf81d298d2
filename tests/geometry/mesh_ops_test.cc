#include "core/geometry/mesh_ops.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/databases/tube_model.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

// Unit cube [0,1]³, 12 outward triangles.
TriMesh Cube() {
  TriMesh m;
  m.vertices.resize(8, 3);
  for (int i = 0; i < 8; ++i) m.vertices.row(i) << (i & 1), (i >> 1) & 1, (i >> 2) & 1;
  m.faces.resize(12, 3);
  m.faces << 0, 2, 1, 1, 2, 3,  // z = 0 (normal −z)
      4, 5, 6, 5, 7, 6,         // z = 1
      0, 1, 4, 1, 5, 4,         // y = 0
      2, 6, 3, 3, 6, 7,         // y = 1
      0, 4, 2, 2, 4, 6,         // x = 0
      1, 3, 5, 3, 7, 5;         // x = 1
  return m;
}

TEST(MeshOps, CubeAreaVolumeAndManifold) {
  const TriMesh cube = Cube();
  EXPECT_NEAR(SurfaceArea(cube), 6.0, 1e-12);
  EXPECT_NEAR(SignedVolume(cube), 1.0, 1e-12);
  EXPECT_TRUE(CheckClosedManifold(cube).ok()) << CheckClosedManifold(cube);
  EXPECT_EQ(UniqueEdges(cube.faces).rows(), 18);
}

TEST(MeshOps, EdgesWithFacesPairTheFacesOnEitherSide) {
  TriMesh cube = Cube();
  const std::vector<EdgeFaces> edges = EdgesWithFaces(cube.faces);
  ASSERT_EQ(edges.size(), 18u);
  for (const EdgeFaces& e : edges) {
    EXPECT_LT(e.v0, e.v1);
    ASSERT_GE(e.f1, 0) << "a closed mesh has two faces on every edge";
    EXPECT_NE(e.f0, e.f1);
    for (const int f : {e.f0, e.f1}) {
      int hits = 0;
      for (int k = 0; k < 3; ++k) hits += cube.faces(f, k) == e.v0 || cube.faces(f, k) == e.v1;
      EXPECT_EQ(hits, 2) << "face " << f << " holds edge " << e.v0 << "-" << e.v1;
    }
  }
  // An open mesh: the two triangles of one side share one edge; the other four are boundary.
  const Faces side = cube.faces.topRows(2);
  const std::vector<EdgeFaces> open = EdgesWithFaces(side);
  ASSERT_EQ(open.size(), 5u);
  int boundary = 0;
  for (const EdgeFaces& e : open) boundary += e.f1 < 0;
  EXPECT_EQ(boundary, 4);
}

TEST(MeshOps, VertexNormalsPointOutward) {
  const TriMesh cube = Cube();
  const Vertices n = VertexNormals(cube);
  const Eigen::RowVector3d centre(0.5, 0.5, 0.5);
  for (int v = 0; v < 8; ++v) {
    EXPECT_NEAR(n.row(v).norm(), 1.0, 1e-12);
    EXPECT_GT(n.row(v).dot(cube.vertices.row(v) - centre), 0.5) << "vertex " << v;
  }
  const Vertices fn = FaceNormals(cube);
  EXPECT_NEAR(fn(0, 2), -1.0, 1e-12);
  EXPECT_NEAR(fn(2, 2), 1.0, 1e-12);
}

TEST(MeshOps, AdjacencyAndLaplacian) {
  const TriMesh cube = Cube();
  const auto adj = VertexAdjacency(cube.faces, 8);
  // No face diagonal ends at corner 0: its neighbours are the ends of its three cube edges.
  EXPECT_THAT(adj[0], ::testing::ElementsAre(1, 2, 4));
  const Eigen::SparseMatrix<double> l = CombinatorialLaplacian(cube.faces, 8);
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(8);
  EXPECT_NEAR((l * ones).norm(), 0.0, 1e-12);  // rows sum to zero
  for (int v = 0; v < 8; ++v) EXPECT_EQ(l.coeff(v, v), static_cast<double>(adj[v].size()));
  EXPECT_EQ(l.coeff(0, 1), -1.0);
  EXPECT_EQ(l.coeff(0, 7), 0.0);
}

TEST(MeshOps, ConnectedComponentsOfTwoCubes) {
  TriMesh a = Cube();
  TriMesh two;
  two.vertices.resize(16, 3);
  two.vertices << a.vertices, (a.vertices.array() + 3.0).matrix();
  two.faces.resize(24, 3);
  two.faces << a.faces, (a.faces.array() + 8).matrix();
  const Components c = ConnectedComponents(two.faces, 17);  // vertex 16 is isolated
  EXPECT_EQ(c.count, 3);
  EXPECT_EQ(c.label[0], 0);
  EXPECT_EQ(c.label[15], 1);
  EXPECT_EQ(c.label[16], 2);
}

TEST(MeshOps, ManifoldCheckFindsHolesAndFlips) {
  TriMesh holed = Cube();
  holed.faces.conservativeResize(11, 3);
  EXPECT_THAT(std::string(CheckClosedManifold(holed).message()),
              HasSubstr("borders only one face"));
  TriMesh flipped = Cube();
  flipped.faces.row(3) << 1, 3, 2;
  EXPECT_THAT(std::string(CheckClosedManifold(flipped).message()), HasSubstr("same direction"));
}

TEST(MeshOps, TubeModelMeshIsClosedManifoldOfRequestedSize) {
  auto model = MakeTubeModel(TubeModelOptions{});
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_EQ(model->NumVertices(), 12502);
  EXPECT_EQ(model->NumFaces(), 25000);
  EXPECT_TRUE(CheckClosedManifold(model->template_mesh).ok())
      << CheckClosedManifold(model->template_mesh);
  EXPECT_GT(SignedVolume(model->template_mesh), 0.0);
}

}  // namespace
}  // namespace scape
