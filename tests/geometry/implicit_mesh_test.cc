#include "core/geometry/implicit_mesh.h"

#include <cmath>
#include <limits>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/geometry/mesh_ops.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

constexpr double kPi = 3.14159265358979323846;

Eigen::AlignedBox3d Box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  return Eigen::AlignedBox3d(lo, hi);
}

// Signed distance to the sphere of `radius` around `centre`.
auto SphereField(const Eigen::Vector3d& centre, double radius) {
  return [centre, radius](const Eigen::Vector3d& p) { return (p - centre).norm() - radius; };
}

TEST(ImplicitMesh, SphereIsClosedOutwardAndAccurate) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> shift(-0.1, 0.1);
  // A random centre so that the sphere is not aligned with the grid.
  const Eigen::Vector3d centre(shift(rng), shift(rng), shift(rng));
  const double cell = 0.05;
  const auto mesh = PolygonizeImplicit(
      SphereField(centre, 1.0),
      Box(Eigen::Vector3d::Constant(-1.3), Eigen::Vector3d::Constant(1.3)), cell);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_TRUE(CheckClosedManifold(*mesh).ok()) << CheckClosedManifold(*mesh);
  EXPECT_EQ(EulerCharacteristic(*mesh), 2);
  EXPECT_EQ(ConnectedComponents(mesh->faces, mesh->NumVertices()).count, 1);
  EXPECT_GT(SignedVolume(*mesh), 0);
  EXPECT_NEAR(SignedVolume(*mesh), 4.0 / 3.0 * kPi, 0.01 * 4.0 / 3.0 * kPi);
  double max_error = 0;
  for (int v = 0; v < mesh->NumVertices(); ++v) {
    const Eigen::Vector3d p = mesh->vertices.row(v).transpose();
    max_error = std::max(max_error, std::abs((p - centre).norm() - 1.0));
  }
  EXPECT_LT(max_error, 0.5 * cell);
  // Every face has positive area, and the faces turned inward carry no measurable area.
  const Vertices normals = FaceNormals(*mesh);
  double inward_area = 0, total_area = 0;
  for (int f = 0; f < mesh->NumFaces(); ++f) {
    const Eigen::Vector3d a = mesh->vertices.row(mesh->faces(f, 0)).transpose();
    const Eigen::Vector3d b = mesh->vertices.row(mesh->faces(f, 1)).transpose();
    const Eigen::Vector3d c = mesh->vertices.row(mesh->faces(f, 2)).transpose();
    const double area = 0.5 * (b - a).cross(c - a).norm();
    ASSERT_GT(area, 0) << "face " << f;
    total_area += area;
    const Eigen::Vector3d radial = ((a + b + c) / 3 - centre).normalized();
    if (normals.row(f).dot(radial.transpose()) < 0.5) inward_area += area;
  }
  EXPECT_LT(inward_area, 1e-4 * total_area);
}

TEST(ImplicitMesh, EvaluatesTheFieldOncePerGridPoint) {
  int calls = 0;
  const auto sphere = SphereField(Eigen::Vector3d::Constant(0.5), 0.3);
  const auto mesh = PolygonizeImplicit(
      [&](const Eigen::Vector3d& p) {
        ++calls;
        return sphere(p);
      },
      Box(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()), 0.1);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_EQ(calls, 11 * 11 * 11);
  EXPECT_TRUE(CheckClosedManifold(*mesh).ok());
}

TEST(ImplicitMesh, TorusHasGenusOne) {
  const double major = 1.0, minor = 0.35;
  const auto torus = [&](const Eigen::Vector3d& p) {
    const double ring = std::hypot(p.x(), p.y()) - major;
    return std::hypot(ring, p.z()) - minor;
  };
  const auto mesh = PolygonizeImplicit(
      torus, Box(Eigen::Vector3d(-1.5, -1.5, -0.5), Eigen::Vector3d(1.5, 1.5, 0.5)), 0.05);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_TRUE(CheckClosedManifold(*mesh).ok()) << CheckClosedManifold(*mesh);
  EXPECT_EQ(EulerCharacteristic(*mesh), 0);
  EXPECT_EQ(ConnectedComponents(mesh->faces, mesh->NumVertices()).count, 1);
  EXPECT_NEAR(SignedVolume(*mesh), 2 * kPi * kPi * major * minor * minor,
              0.02 * 2 * kPi * kPi * major * minor * minor);
}

TEST(ImplicitMesh, SeparatedSpheresGiveTwoComponents) {
  const auto left = SphereField(Eigen::Vector3d(-1.3, 0, 0), 1.0);
  const auto right = SphereField(Eigen::Vector3d(1.3, 0, 0), 1.0);
  const auto mesh = PolygonizeImplicit(
      [&](const Eigen::Vector3d& p) { return std::min(left(p), right(p)); },
      Box(Eigen::Vector3d(-2.5, -1.2, -1.2), Eigen::Vector3d(2.5, 1.2, 1.2)), 0.07);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_TRUE(CheckClosedManifold(*mesh).ok()) << CheckClosedManifold(*mesh);
  EXPECT_EQ(ConnectedComponents(mesh->faces, mesh->NumVertices()).count, 2);
  EXPECT_EQ(EulerCharacteristic(*mesh), 4);
}

TEST(ImplicitMesh, ZeroValuesAtGridPointsStayManifold) {
  // A sphere of radius 0.625 through many points of a 0.125 grid (e.g. (0.375, 0.5, 0)), where
  // the field is exactly 0.
  const auto mesh =
      PolygonizeImplicit([](const Eigen::Vector3d& p) { return p.squaredNorm() - 0.390625; },
                         Box(Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1)), 0.125);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_TRUE(CheckClosedManifold(*mesh).ok()) << CheckClosedManifold(*mesh);
  EXPECT_EQ(EulerCharacteristic(*mesh), 2);
  EXPECT_GT(SignedVolume(*mesh), 0);
}

TEST(ImplicitMesh, RejectsFieldNegativeOnTheBoundary) {
  const auto mesh =
      PolygonizeImplicit(SphereField(Eigen::Vector3d::Zero(), 1.0),
                         Box(Eigen::Vector3d::Constant(-0.9), Eigen::Vector3d::Constant(0.9)), 0.1);
  ASSERT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), HasSubstr("negative on the box boundary at ("));
}

TEST(ImplicitMesh, RejectsBadArguments) {
  const auto sphere = SphereField(Eigen::Vector3d::Zero(), 1.0);
  const auto box = Box(Eigen::Vector3d::Constant(-2), Eigen::Vector3d::Constant(2));
  for (const double cell : {0.0, -0.1, std::numeric_limits<double>::quiet_NaN(),
                            std::numeric_limits<double>::infinity()}) {
    const auto mesh = PolygonizeImplicit(sphere, box, cell);
    ASSERT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument) << cell;
    EXPECT_THAT(mesh.status().message(), HasSubstr("cell_size")) << cell;
  }
  auto mesh = PolygonizeImplicit(sphere, Eigen::AlignedBox3d(), 0.1);
  ASSERT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), HasSubstr("box is empty"));
  mesh = PolygonizeImplicit(sphere, box, 1e-4);
  ASSERT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), HasSubstr("too many cells"));
  mesh = PolygonizeImplicit([](const Eigen::Vector3d&) { return 1.0; }, box, 0.5);
  ASSERT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), HasSubstr("no surface"));
  mesh = PolygonizeImplicit(
      [](const Eigen::Vector3d& p) {
        return p.norm() < 0.5 ? std::numeric_limits<double>::quiet_NaN() : 1.0;
      },
      box, 0.5);
  ASSERT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), HasSubstr("not finite"));
}

}  // namespace
}  // namespace scape
