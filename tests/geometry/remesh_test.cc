#include "core/geometry/remesh.h"

#include <cmath>
#include <limits>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/geometry/implicit_mesh.h"
#include "core/geometry/mesh_ops.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

constexpr double kPi = 3.14159265358979323846;

// Marching-tetrahedra mesh of the unit sphere around `centre` (cell 0.05): thin triangles included.
TriMesh PolygonizedSphere(const Eigen::Vector3d& centre) {
  auto mesh =
      PolygonizeImplicit([&](const Eigen::Vector3d& p) { return (p - centre).norm() - 1.0; },
                         Eigen::AlignedBox3d(centre - Eigen::Vector3d::Constant(1.3),
                                             centre + Eigen::Vector3d::Constant(1.3)),
                         0.05);
  EXPECT_TRUE(mesh.ok()) << mesh.status();
  return mesh.ok() ? *std::move(mesh) : TriMesh();
}

SurfaceProjection OntoSphere(const Eigen::Vector3d& centre) {
  return [centre](const Eigen::Vector3d& p) -> Eigen::Vector3d {
    return centre + (p - centre).normalized();
  };
}

// Unit cube [0,1]³, 12 outward triangles.
TriMesh Cube() {
  TriMesh m;
  m.vertices.resize(8, 3);
  for (int i = 0; i < 8; ++i) m.vertices.row(i) << (i & 1), (i >> 1) & 1, (i >> 2) & 1;
  m.faces.resize(12, 3);
  m.faces << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4,
      6, 1, 3, 5, 3, 7, 5;
  return m;
}

void ExpectGoodQuality(const TriMesh& mesh, double target) {
  const MeshQuality q = MeasureMeshQuality(mesh);
  EXPECT_NEAR(q.mean_edge, target, 0.1 * target);
  EXPECT_GT(q.mean_min_angle_deg, 45);
  EXPECT_LT(q.frac_below_20deg, 0.01);
  EXPECT_GT(q.min_angle_deg, 5);
  EXPECT_GT(q.frac_valence_5_to_7, 0.9);
  EXPECT_LT(q.max_edge, 4.0 / 3.0 * target * 1.2);
}

TEST(Remesh, SphereBecomesUniformAndStaysOnTheSphere) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> shift(-0.1, 0.1);
  const Eigen::Vector3d centre(shift(rng), shift(rng), shift(rng));
  const TriMesh input = PolygonizedSphere(centre);
  ASSERT_GT(input.NumFaces(), 0);
  RemeshOptions options;
  options.target_edge_length = 0.08;
  const auto mesh = IsotropicRemesh(input, options, OntoSphere(centre));
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_TRUE(CheckClosedManifold(*mesh).ok()) << CheckClosedManifold(*mesh);
  EXPECT_EQ(EulerCharacteristic(*mesh), 2);
  EXPECT_EQ(ConnectedComponents(mesh->faces, mesh->NumVertices()).count, 1);
  EXPECT_GT(SignedVolume(*mesh), 0);
  EXPECT_LT(mesh->NumVertices(), input.NumVertices() / 2);
  ExpectGoodQuality(*mesh, options.target_edge_length);
  for (int v = 0; v < mesh->NumVertices(); ++v) {
    ASSERT_NEAR((mesh->vertices.row(v).transpose() - centre).norm(), 1.0, 1e-6) << v;
  }
  // Every vertex is used (indices compacted).
  std::vector<char> used(mesh->NumVertices(), 0);
  for (int f = 0; f < mesh->NumFaces(); ++f) {
    for (int k = 0; k < 3; ++k) used[mesh->faces(f, k)] = 1;
  }
  EXPECT_EQ(std::count(used.begin(), used.end(), 1), mesh->NumVertices());
}

TEST(Remesh, NoisySphereIsCleanedUp) {
  const TriMesh clean = PolygonizedSphere(Eigen::Vector3d::Zero());
  TriMesh input = clean;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.01);
  for (int v = 0; v < input.NumVertices(); ++v) {
    input.vertices.row(v) += Eigen::RowVector3d(noise(rng), noise(rng), noise(rng));
  }
  RemeshOptions options;
  options.target_edge_length = 0.1;
  const auto mesh = IsotropicRemesh(input, options, OntoSphere(Eigen::Vector3d::Zero()));
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_TRUE(CheckClosedManifold(*mesh).ok()) << CheckClosedManifold(*mesh);
  EXPECT_EQ(EulerCharacteristic(*mesh), 2);
  ExpectGoodQuality(*mesh, options.target_edge_length);
}

TEST(Remesh, TorusKeepsItsGenus) {
  const double major = 1.0, minor = 0.35;
  const auto mt = PolygonizeImplicit(
      [&](const Eigen::Vector3d& p) {
        return std::hypot(std::hypot(p.x(), p.y()) - major, p.z()) - minor;
      },
      Eigen::AlignedBox3d(Eigen::Vector3d(-1.5, -1.5, -0.5), Eigen::Vector3d(1.5, 1.5, 0.5)), 0.05);
  ASSERT_TRUE(mt.ok()) << mt.status();
  // Closest point on the torus: towards the nearest point of the core circle.
  const SurfaceProjection onto_torus = [&](const Eigen::Vector3d& p) -> Eigen::Vector3d {
    const Eigen::Vector3d ring = major * Eigen::Vector3d(p.x(), p.y(), 0).normalized();
    return ring + minor * (p - ring).normalized();
  };
  RemeshOptions options;
  options.target_edge_length = 0.07;
  const auto mesh = IsotropicRemesh(*mt, options, onto_torus);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_TRUE(CheckClosedManifold(*mesh).ok()) << CheckClosedManifold(*mesh);
  EXPECT_EQ(EulerCharacteristic(*mesh), 0);
  EXPECT_EQ(ConnectedComponents(mesh->faces, mesh->NumVertices()).count, 1);
  EXPECT_NEAR(SignedVolume(*mesh), 2 * kPi * kPi * major * minor * minor,
              0.03 * 2 * kPi * kPi * major * minor * minor);
  ExpectGoodQuality(*mesh, options.target_edge_length);
}

TEST(Remesh, WithoutProjectionKeepsTheShape) {
  const TriMesh input = PolygonizedSphere(Eigen::Vector3d::Zero());
  RemeshOptions options;
  options.target_edge_length = 0.1;
  options.iterations = 5;
  const auto mesh = IsotropicRemesh(input, options);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_TRUE(CheckClosedManifold(*mesh).ok()) << CheckClosedManifold(*mesh);
  EXPECT_EQ(EulerCharacteristic(*mesh), 2);
  EXPECT_NEAR(SignedVolume(*mesh), SignedVolume(input), 0.03 * SignedVolume(input));
  for (int v = 0; v < mesh->NumVertices(); ++v) {
    EXPECT_NEAR(mesh->vertices.row(v).norm(), 1.0, 0.05) << v;
  }
}

TEST(Remesh, RefinesAndCoarsensWithoutBreakingTopology) {
  // Refine a 12-triangle cube.
  RemeshOptions options;
  options.target_edge_length = 0.1;
  auto mesh = IsotropicRemesh(Cube(), options);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_TRUE(CheckClosedManifold(*mesh).ok()) << CheckClosedManifold(*mesh);
  EXPECT_EQ(EulerCharacteristic(*mesh), 2);
  EXPECT_GT(mesh->NumVertices(), 500);
  // Coarsen a sphere and two tori far below their feature size: topology survives.
  const TriMesh sphere = PolygonizedSphere(Eigen::Vector3d::Zero());
  options.target_edge_length = 1.5;
  mesh = IsotropicRemesh(sphere, options, OntoSphere(Eigen::Vector3d::Zero()));
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_TRUE(CheckClosedManifold(*mesh).ok()) << CheckClosedManifold(*mesh);
  EXPECT_EQ(EulerCharacteristic(*mesh), 2);
  EXPECT_LT(mesh->NumVertices(), 30);
  const auto tori = PolygonizeImplicit(
      [](const Eigen::Vector3d& p) {
        const Eigen::Vector3d q = p - Eigen::Vector3d(p.x() > 0 ? 0.6 : -0.6, 0, 0);
        return std::hypot(std::hypot(q.x(), q.y()) - 0.4, q.z()) - 0.15;
      },
      Eigen::AlignedBox3d(Eigen::Vector3d(-1.3, -0.7, -0.3), Eigen::Vector3d(1.3, 0.7, 0.3)), 0.04);
  ASSERT_TRUE(tori.ok()) << tori.status();
  ASSERT_EQ(EulerCharacteristic(*tori), 0);
  for (const double target : {0.3, 1.0}) {
    options.target_edge_length = target;
    mesh = IsotropicRemesh(*tori, options);
    ASSERT_TRUE(mesh.ok()) << mesh.status();
    ASSERT_TRUE(CheckClosedManifold(*mesh).ok()) << CheckClosedManifold(*mesh);
    EXPECT_EQ(EulerCharacteristic(*mesh), 0) << target;
    EXPECT_EQ(ConnectedComponents(mesh->faces, mesh->NumVertices()).count, 2) << target;
  }
}

TEST(Remesh, RejectsBadOptions) {
  const TriMesh cube = Cube();
  struct Case {
    RemeshOptions options;
    const char* field;
  };
  std::vector<Case> cases;
  RemeshOptions ok;
  ok.target_edge_length = 0.2;
  EXPECT_TRUE(ok.Validate().ok());
  for (const double length : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN()}) {
    cases.push_back({ok, "target_edge_length"});
    cases.back().options.target_edge_length = length;
  }
  cases.push_back({ok, "iterations"});
  cases.back().options.iterations = 0;
  for (const double relaxation : {0.0, 1.5}) {
    cases.push_back({ok, "relaxation"});
    cases.back().options.relaxation = relaxation;
  }
  for (const Case& c : cases) {
    const auto mesh = IsotropicRemesh(cube, c.options);
    ASSERT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument) << c.field;
    EXPECT_THAT(mesh.status().message(), HasSubstr(c.field));
  }
  RemeshOptions tiny = ok;
  tiny.target_edge_length = 1e-5;
  const auto mesh = IsotropicRemesh(cube, tiny);
  ASSERT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), HasSubstr("target_edge_length"));
}

TEST(Remesh, RejectsBadMeshes) {
  RemeshOptions options;
  options.target_edge_length = 0.2;
  // A hole.
  TriMesh open = Cube();
  open.faces.conservativeResize(11, 3);
  auto mesh = IsotropicRemesh(open, options);
  ASSERT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), HasSubstr("hole"));
  // Two cubes touching at a vertex.
  TriMesh pinched;
  pinched.vertices.resize(15, 3);
  pinched.vertices.topRows(8) = Cube().vertices;
  pinched.vertices.bottomRows(7) = Cube().vertices.bottomRows(7).array() + 1.0;
  pinched.faces = Cube().faces;
  pinched.faces.conservativeResize(24, 3);
  for (int f = 0; f < 12; ++f) {
    for (int k = 0; k < 3; ++k) {
      const int v = Cube().faces(f, k);
      pinched.faces(12 + f, k) = v == 0 ? 7 : v + 7;
    }
  }
  mesh = IsotropicRemesh(pinched, options);
  ASSERT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), HasSubstr("non-manifold vertex"));
  // An index out of range and a non-finite vertex.
  TriMesh bad = Cube();
  bad.faces(3, 1) = 8;
  mesh = IsotropicRemesh(bad, options);
  ASSERT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), HasSubstr("out of range"));
  bad = Cube();
  bad.vertices(2, 0) = std::numeric_limits<double>::quiet_NaN();
  mesh = IsotropicRemesh(bad, options);
  ASSERT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), HasSubstr("not finite"));
  // A projection that diverges.
  mesh = IsotropicRemesh(Cube(), options,
                         [](const Eigen::Vector3d& p) -> Eigen::Vector3d { return 1000 * p; });
  ASSERT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), HasSubstr("surface area grew"));
  // A projection that fails.
  mesh = IsotropicRemesh(Cube(), options, [](const Eigen::Vector3d&) -> Eigen::Vector3d {
    return Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  });
  ASSERT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), HasSubstr("projection"));
}

TEST(Remesh, MeasureMeshQualityOfACube) {
  const MeshQuality q = MeasureMeshQuality(Cube());
  EXPECT_DOUBLE_EQ(q.min_edge, 1.0);
  EXPECT_DOUBLE_EQ(q.max_edge, std::sqrt(2.0));
  EXPECT_NEAR(q.mean_edge, (12 + 6 * std::sqrt(2.0)) / 18, 1e-12);
  EXPECT_NEAR(q.min_angle_deg, 45, 1e-9);
  EXPECT_NEAR(q.mean_min_angle_deg, 45, 1e-9);
  EXPECT_EQ(q.frac_below_20deg, 0);
  EXPECT_EQ(q.frac_below_30deg, 0);
  // Cube vertices have valence 4 or 5 in this triangulation.
  int five = 0;
  const auto adjacency = VertexAdjacency(Cube().faces, 8);
  for (const auto& n : adjacency) five += n.size() == 5;
  EXPECT_DOUBLE_EQ(q.frac_valence_5_to_7, five / 8.0);
  EXPECT_EQ(MeasureMeshQuality(TriMesh()).mean_edge, 0);
}

}  // namespace
}  // namespace scape
