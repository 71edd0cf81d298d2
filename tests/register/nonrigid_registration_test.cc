#include "core/register/nonrigid_registration.h"

#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "core/geometry/mesh_ops.h"
#include "core/geometry/primitives.h"
#include "core/geometry/remesh.h"
#include "core/register/surface_index.h"

namespace scape {
namespace {

using Vec3 = Eigen::Vector3d;

// A smooth, non-affine deformation of the unit sphere: slightly stretched along x, its top bent
// over to +y by up to `bend` metres, and moved. Known truth for where each sphere point goes.
Vec3 Deform(const Vec3& p, double bend) {
  Vec3 q(1.05 * p.x(), 0.97 * p.y(), p.z());
  q.y() += bend * (p.z() + 1) * (p.z() + 1) / 4;
  return q + Vec3(0.05, -0.02, 0.1);
}

TriMesh Deformed(const TriMesh& mesh, double bend) {
  TriMesh out = mesh;
  for (int i = 0; i < out.NumVertices(); ++i)
    out.vertices.row(i) = Deform(mesh.vertices.row(i).transpose(), bend).transpose();
  return out;
}

// A target with another topology: the deformed sphere remeshed isotropically.
TriMesh OtherTopology(const TriMesh& mesh, double edge) {
  RemeshOptions o;
  o.target_edge_length = edge;
  o.iterations = 5;
  auto remeshed = IsotropicRemesh(mesh, o);
  EXPECT_TRUE(remeshed.ok()) << remeshed.status();
  return *remeshed;
}

TEST(SurfaceIndexTest, ClosestPointLiesInsideTrianglesAndRespectsNormals) {
  // One square of two triangles in z = 0, facing +z.
  TargetSurface t;
  t.points.resize(4, 3);
  t.points << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0;
  t.faces.resize(2, 3);
  t.faces << 0, 1, 2, 0, 2, 3;
  auto index = SurfaceIndex::Build(t, "square");
  ASSERT_TRUE(index.ok()) << index.status();
  SurfaceMatch m;
  ASSERT_TRUE(index->Closest(Vec3(0.3, 0.6, 0.2), Vec3::UnitZ(), 0.0, &m));
  EXPECT_NEAR((m.point - Vec3(0.3, 0.6, 0)).norm(), 0, 1e-12);  // not a corner
  EXPECT_NEAR(m.distance, 0.2, 1e-12);
  EXPECT_FALSE(m.on_boundary);
  // A query facing away finds nothing compatible.
  EXPECT_FALSE(index->Closest(Vec3(0.3, 0.6, 0.2), -Vec3::UnitZ(), 0.0, &m));
  // Beyond the square's edge: the match is on the boundary.
  ASSERT_TRUE(index->Closest(Vec3(1.5, 0.5, 0.1), Vec3::UnitZ(), 0.0, &m));
  EXPECT_TRUE(m.on_boundary);
  EXPECT_NEAR(m.point.x(), 1.0, 1e-12);
  EXPECT_NEAR(index->resolution(), (4 + std::sqrt(2.0)) / 5, 1e-12);
}

// Unused vertices are never matched and zero-area faces are skipped, even where they lie nearest.
TEST(SurfaceIndexTest, IgnoresUnusedVerticesAndDegenerateFaces) {
  TargetSurface t;
  t.points.resize(8, 3);
  t.points << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0,      // the square, facing +z
      0.5, 0.5, 0.3,                                   // used by no face, right above the query
      0.5, 0.5, 0.25, 0.5, 0.5, 0.25, 0.6, 0.5, 0.25;  // a zero-area face near the query
  t.faces.resize(3, 3);
  t.faces << 0, 1, 2, 0, 2, 3, 5, 6, 7;
  auto index = SurfaceIndex::Build(t, "square");
  ASSERT_TRUE(index.ok()) << index.status();
  for (int neighbours : {1, 2, 8}) {
    SurfaceMatch m;
    ASSERT_TRUE(index->Closest(Vec3(0.5, 0.5, 0.28), Vec3::UnitZ(), -2.0, &m, neighbours))
        << neighbours;
    EXPECT_TRUE(m.point.allFinite());
    EXPECT_LE(m.face, 1) << "matched the degenerate face";
    EXPECT_NEAR(m.distance, 0.28, 1e-12);
    EXPECT_NEAR(m.barycentric.sum(), 1.0, 1e-12);
  }
}

TEST(SurfaceIndexTest, RejectsBadTargetsNamingThem) {
  TargetSurface cloud;
  cloud.points = Vertices::Random(10, 3);
  auto no_normals = SurfaceIndex::Build(cloud, "scan.ply");
  ASSERT_FALSE(no_normals.ok());
  EXPECT_NE(no_normals.status().message().find("scan.ply"), std::string::npos);
  EXPECT_NE(no_normals.status().message().find("normal"), std::string::npos);
  cloud.normals = Vertices::Ones(10, 3);
  cloud.points(7, 1) = std::numeric_limits<double>::quiet_NaN();
  auto nan = SurfaceIndex::Build(cloud, "scan.ply");
  ASSERT_FALSE(nan.ok());
  EXPECT_NE(nan.status().message().find("point 7"), std::string::npos);
  TargetSurface bad_face;
  bad_face.points = Vertices::Random(5, 3);
  bad_face.faces.resize(1, 3);
  bad_face.faces << 0, 1, 9;
  auto out_of_range = SurfaceIndex::Build(bad_face, "scan.obj");
  ASSERT_FALSE(out_of_range.ok());
  EXPECT_NE(out_of_range.status().message().find("face 0"), std::string::npos);
}

TEST(SurfaceIndexTest, PointCloudMatchesNearestCompatiblePoint) {
  const TriMesh sphere = UvSphere(Vec3::Zero(), 1.0, 40, 20);
  TargetSurface cloud;
  cloud.points = sphere.vertices;
  cloud.normals = VertexNormals(sphere);
  auto index = SurfaceIndex::Build(cloud, "cloud");
  ASSERT_TRUE(index.ok()) << index.status();
  EXPECT_FALSE(index->is_mesh());
  SurfaceMatch m;
  const Vec3 p(0.0, 0.0, 1.2);
  ASSERT_TRUE(index->Closest(p, Vec3::UnitZ(), 0.0, &m));
  EXPECT_NEAR(m.distance, 0.2, 1e-9);
  // Seen from inside (normal pointing in) the outward points are incompatible.
  EXPECT_FALSE(index->Closest(Vec3(0, 0, 0.5), -Vec3::UnitZ(), 0.5, &m, 4));
}

TEST(NonrigidRegistrationTest, SeedScheduleIsTheSeeds) {
  const std::vector<RegistrationStage> s = SeedSchedule();
  ASSERT_EQ(s.size(), 5u);
  EXPECT_EQ(s[0].alpha, 0);
  EXPECT_EQ(s[0].gamma, 10);
  EXPECT_NEAR(s[1].alpha, 0.5, 1e-12);
  EXPECT_NEAR(s[4].alpha, 100, 1e-9);
  for (int k = 1; k < 5; ++k) EXPECT_EQ(s[k].gamma, 1);
}

// Registers the sphere onto its deformation in another topology, guided by six markers, and checks
// both the fit (distance to the target) and the correspondence (where each source vertex went
// against the deformation's truth).
TEST(NonrigidRegistrationTest, RecoversAKnownDeformationAcrossTopologies) {
  const TriMesh source = UvSphere(Vec3::Zero(), 1.0, 48, 25);
  const double bend = 0.4;
  const TriMesh target_mesh = OtherTopology(Deformed(source, bend), 0.09);
  ASSERT_NE(target_mesh.NumVertices(), source.NumVertices());
  auto index = SurfaceIndex::Build(TargetSurface{target_mesh.vertices, {}, target_mesh.faces}, "t");
  ASSERT_TRUE(index.ok()) << index.status();

  // Markers: the source vertices nearest the six axis extremes, onto their deformed positions.
  std::vector<RegistrationMarker> markers;
  for (const Vec3& axis : std::vector<Vec3>{Vec3::UnitX(), -Vec3::UnitX(), Vec3::UnitY(),
                                            -Vec3::UnitY(), Vec3::UnitZ(), -Vec3::UnitZ()}) {
    int best = 0;
    for (int i = 0; i < source.NumVertices(); ++i)
      if ((source.vertices.row(i).transpose() - axis).norm() <
          (source.vertices.row(best).transpose() - axis).norm())
        best = i;
    markers.push_back({best, Deform(source.vertices.row(best).transpose(), bend)});
  }
  NonrigidOptions options;
  options.threads = 2;
  auto r = RegisterNonrigid(source, *index, markers, options);
  ASSERT_TRUE(r.ok()) << r.status();

  double distance = 0, correspondence = 0, start = 0;
  for (int i = 0; i < source.NumVertices(); ++i) {
    const Vec3 truth = Deform(source.vertices.row(i).transpose(), bend);
    distance += r->distance[i];
    correspondence += (r->vertices.row(i).transpose() - truth).norm();
    start += (source.vertices.row(i).transpose() - truth).norm();
  }
  distance /= source.NumVertices();
  correspondence /= source.NumVertices();
  start /= source.NumVertices();
  // On the surface (the target's faceting is ~4 mm deep at this edge length)...
  EXPECT_LT(distance, 0.004);
  EXPECT_LT(r->rms_m, 0.006);
  // ...and near the truth: a small fraction of the motion the registration explained.
  // (The seed's energy lets vertices slide along the surface where the Laplacian barely resists:
  // a residual of some 2 cm on this unit sphere.)
  EXPECT_LT(correspondence, 0.15 * start) << "start " << start;
  EXPECT_LT(correspondence, 0.03);
  EXPECT_LT(r->marker_rms_m, 0.02);
  int matched = 0;
  for (uint8_t m : r->matched) matched += m;
  EXPECT_GT(matched, 0.95 * source.NumVertices());
}

// A target with a hole: matches on the hole's rim are ignored, and the Laplacian fills the hole
// with the source's shape instead of pulling the vertices onto the rim. Outlier rejection is off,
// so that the rim rule alone is tested.
TEST(NonrigidRegistrationTest, IgnoresTheRimOfHoles) {
  const TriMesh source = UvSphere(Vec3::Zero(), 1.0, 40, 21);
  TriMesh target = Deformed(source, 0.0);
  // Cut the cap z > 0.8.
  std::vector<int> kept;
  for (int f = 0; f < target.NumFaces(); ++f) {
    double z = 0;
    for (int k = 0; k < 3; ++k) z += source.vertices(target.faces(f, k), 2) / 3;
    if (z < 0.8) kept.push_back(f);
  }
  Faces faces(kept.size(), 3);
  for (size_t k = 0; k < kept.size(); ++k) faces.row(k) = target.faces.row(kept[k]);
  target.faces = faces;
  auto index = SurfaceIndex::Build(TargetSurface{target.vertices, {}, target.faces}, "holey");
  ASSERT_TRUE(index.ok()) << index.status();
  std::vector<RegistrationMarker> markers;
  for (int i = 0; i < source.NumVertices(); i += 97)
    if (source.vertices(i, 2) < 0.5)
      markers.push_back({i, Deform(source.vertices.row(i).transpose(), 0.0)});
  // Mean error of the cap's vertices against the truth, with and without the rim rule.
  double cap_error[2] = {0, 0};
  for (int ignore = 0; ignore < 2; ++ignore) {
    NonrigidOptions options;
    options.ignore_boundary = ignore == 1;
    options.outlier_factor = 1e6;
    auto r = RegisterNonrigid(source, *index, markers, options);
    ASSERT_TRUE(r.ok()) << r.status();
    int count = 0;
    for (int i = 0; i < source.NumVertices(); ++i) {
      if (source.vertices(i, 2) <= 0.8) continue;
      cap_error[ignore] +=
          (r->vertices.row(i).transpose() - Deform(source.vertices.row(i).transpose(), 0.0)).norm();
      ++count;
    }
    cap_error[ignore] /= count;
  }
  EXPECT_LT(cap_error[1], 0.02);
  EXPECT_LT(cap_error[1], 0.5 * cap_error[0]) << "without the rim rule " << cap_error[0];
}

// A rigid motion of the source itself (same topology): the registration must undo it exactly.
TEST(NonrigidRegistrationTest, RecoversARigidMotionExactly) {
  const TriMesh source = UvSphere(Vec3::Zero(), 1.0, 32, 17);
  const Eigen::Matrix3d r =
      Eigen::AngleAxisd(0.5, Vec3(0.2, 0.3, 1).normalized()).toRotationMatrix();
  TriMesh target = source;
  for (int i = 0; i < target.NumVertices(); ++i)
    target.vertices.row(i) =
        (r * source.vertices.row(i).transpose() + Vec3(0.3, -0.1, 0.2)).transpose();
  auto index = SurfaceIndex::Build(TargetSurface{target.vertices, {}, target.faces}, "moved");
  ASSERT_TRUE(index.ok());
  std::vector<RegistrationMarker> markers;
  for (int i = 0; i < source.NumVertices(); i += source.NumVertices() / 8)
    markers.push_back({i, target.vertices.row(i).transpose()});
  auto reg = RegisterNonrigid(source, *index, markers);
  ASSERT_TRUE(reg.ok()) << reg.status();
  EXPECT_LT((reg->vertices - target.vertices).rowwise().norm().maxCoeff(), 2e-3);
  EXPECT_LT((reg->vertices - target.vertices).rowwise().norm().mean(), 5e-4);
}

TEST(NonrigidRegistrationTest, BadInputGetsAClearError) {
  const TriMesh source = UvSphere(Vec3::Zero(), 1.0, 12, 7);
  auto index = SurfaceIndex::Build(TargetSurface{source.vertices, {}, source.faces}, "t");
  ASSERT_TRUE(index.ok());
  auto bad_marker = RegisterNonrigid(source, *index, {{source.NumVertices() + 3, Vec3::Zero()}});
  ASSERT_FALSE(bad_marker.ok());
  EXPECT_NE(bad_marker.status().message().find("marker 0"), std::string::npos);
  TriMesh nan_source = source;
  nan_source.vertices(4, 0) = std::numeric_limits<double>::infinity();
  auto nan = RegisterNonrigid(nan_source, *index, {});
  ASSERT_FALSE(nan.ok());
  EXPECT_NE(nan.status().message().find("vertex 4"), std::string::npos);
  NonrigidOptions bad;
  bad.stages = {{1.0, 0.0, 1.0, 3}};
  auto bad_stage = RegisterNonrigid(source, *index, {}, bad);
  ASSERT_FALSE(bad_stage.ok());
  EXPECT_NE(bad_stage.status().message().find("stage 0"), std::string::npos);
  NonrigidOptions bad_weights;
  bad_weights.vertex_weights = {1.0, 1.0};
  auto weights = RegisterNonrigid(source, *index, {}, bad_weights);
  ASSERT_FALSE(weights.ok());
  EXPECT_NE(weights.status().message().find("vertex_weights"), std::string::npos);
}

}  // namespace
}  // namespace scape
