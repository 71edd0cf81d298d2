#include "core/geometry/level_of_detail.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/databases/tube_model.h"
#include "core/geometry/mesh_ops.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

TEST(LevelOfDetail, CoarseMeshFollowsTheFullMesh) {
  TubeModelOptions o;
  o.rings = 80;
  o.segments = 60;
  const TriMesh full = MakeTubeModel(o).value().template_mesh;
  auto lod = MakeLevelOfDetail(full, 1500);
  ASSERT_TRUE(lod.ok()) << lod.status();
  Vertices coarse;
  lod->Apply(full.vertices, &coarse);
  const TriMesh c{coarse, lod->faces};
  EXPECT_TRUE(CheckClosedManifold(c).ok()) << CheckClosedManifold(c);
  EXPECT_EQ(EulerCharacteristic(c), EulerCharacteristic(full));
  EXPECT_NEAR(c.NumFaces(), 1500, 0.2 * 1500);
  EXPECT_NEAR(SignedVolume(c), SignedVolume(full), 0.03 * SignedVolume(full));
  for (int v = 0; v < lod->NumVertices(); ++v) {
    EXPECT_EQ(lod->weights.row(v).nonZeros(), 3);
    EXPECT_NEAR(lod->weights.row(v).sum(), 1.0, 1e-9);
  }
  // An affine deformation of the full mesh moves the coarse mesh by the same map.
  Eigen::Matrix3d a;
  a << 1.2, 0.1, 0, -0.2, 0.9, 0.3, 0, 0.1, 1.1;
  const Eigen::RowVector3d t(0.5, -1, 2);
  const Vertices moved = (full.vertices * a.transpose()).rowwise() + t;
  Vertices coarse_moved;
  lod->Apply(moved, &coarse_moved);
  const Vertices expected = (coarse * a.transpose()).rowwise() + t;
  EXPECT_LT((coarse_moved - expected).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(LevelOfDetail, ClosestPointOnTriangleRegions) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  Eigen::Vector3d bary;
  EXPECT_TRUE(
      ClosestPointOnTriangle({0.2, 0.3, 5}, a, b, c, &bary).isApprox(Eigen::Vector3d(0.2, 0.3, 0)));
  EXPECT_TRUE(bary.isApprox(Eigen::Vector3d(0.5, 0.2, 0.3)));
  EXPECT_TRUE(ClosestPointOnTriangle({-1, -1, 0}, a, b, c, &bary).isApprox(a));
  EXPECT_TRUE(
      ClosestPointOnTriangle({2, 2, 0}, a, b, c, &bary).isApprox(Eigen::Vector3d(0.5, 0.5, 0)));
  EXPECT_TRUE(
      ClosestPointOnTriangle({0.5, -3, 1}, a, b, c, &bary).isApprox(Eigen::Vector3d(0.5, 0, 0)));
}

TEST(LevelOfDetail, RejectsBadTargets) {
  TubeModelOptions o;
  o.rings = 10;
  o.segments = 10;
  const TriMesh full = MakeTubeModel(o).value().template_mesh;
  auto lod = MakeLevelOfDetail(full, 50);
  ASSERT_FALSE(lod.ok());
  EXPECT_THAT(std::string(lod.status().message()), HasSubstr("target_faces 50"));
}

}  // namespace
}  // namespace scape
