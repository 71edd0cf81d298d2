#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "core/analysis/geodesic.h"
#include "core/analysis/local_coordinates.h"
#include "core/analysis/reconstruct.h"
#include "core/analysis/shape_space.h"
#include "core/geometry/mesh_ops.h"
#include "core/geometry/primitives.h"

namespace scape {
namespace {

Eigen::Matrix3d RandomRotation(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
}

Vertices Moved(const Vertices& v, const Eigen::Matrix3d& r, const Eigen::Vector3d& t) {
  return (v * r.transpose()).rowwise() + t.transpose();
}

// The largest distance between corresponding vertices after the best rigid motion of `a` onto `b`.
double RigidlyAlignedMaxError(const Vertices& a, const Vertices& b) {
  return (AlignedOnto(a, b) - b).rowwise().norm().maxCoeff();
}

// An ellipsoid with a bump: a shape that is not the sphere's, on the sphere's faces.
Vertices Ellipsoid(const TriMesh& sphere) {
  Vertices v = sphere.vertices;
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    v(i, 0) *= 1.3;
    v(i, 2) *= 0.8;
    v(i, 1) += 0.1 * std::exp(-4 * (v(i, 0) * v(i, 0) + v(i, 2) * v(i, 2)));
  }
  return v;
}

// An ellipsoid on a UV sphere's faces with the family's topology and its local coordinates.
struct EllipsoidCase {
  TriMesh sphere;
  Vertices x;
  LaplaceTopology topology;
  LocalOffsets omega;
};
EllipsoidCase MakeEllipsoidCase(double radius, int segments) {
  EllipsoidCase c;
  c.sphere = UvSphere(Eigen::Vector3d::Zero(), radius, segments, segments / 2);
  c.x = Ellipsoid(c.sphere);
  c.topology = LaplaceTopology::Create(c.sphere.faces, c.sphere.NumVertices()).value();
  c.omega = LocalCoordinates(c.topology, c.x).value();
  return c;
}

TEST(LocalCoordinatesTest, RigidMotionsLeaveThemUnchanged) {
  const EllipsoidCase e = MakeEllipsoidCase(1.0, 24);
  const LocalOffsets& a = e.omega;
  std::mt19937_64 rng(3);
  auto b = LocalCoordinates(e.topology, Moved(e.x, RandomRotation(rng), Eigen::Vector3d(1, -2, 3)));
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_GT(a.cwiseAbs().maxCoeff(), 1e-3);  // not all zero
  EXPECT_LT((a - *b).cwiseAbs().maxCoeff(), 1e-12);
  // A scaled mesh scales its coordinates.
  auto c = LocalCoordinates(e.topology, 2 * e.x);
  ASSERT_TRUE(c.ok());
  EXPECT_LT((*c - 2 * a).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(LocalCoordinatesTest, TheyRebuildTheLaplaceOffsets) {
  const EllipsoidCase e = MakeEllipsoidCase(1.0, 16);
  const Vertices& x = e.x;
  const std::vector<Eigen::Matrix3d> frames = LocalFrames(e.topology, x);
  const Vertices delta = LaplaceOffsets(e.topology, x);
  for (int i = 0; i < e.sphere.NumVertices(); ++i) {
    EXPECT_LT((frames[i].transpose() * frames[i] - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(frames[i].determinant(), 1.0, 1e-12);
    // f1 is the outward normal of a convex mesh.
    EXPECT_GT(frames[i].col(0).dot(x.row(i).transpose()), 0) << "vertex " << i;
    EXPECT_LT((frames[i] * e.omega.row(i).transpose() - delta.row(i).transpose()).norm(), 1e-12);
  }
}

TEST(LocalCoordinatesTest, BadInputNamesWhatIsWrong) {
  Faces faces(1, 3);
  faces << 0, 1, 5;
  auto bad = LaplaceTopology::Create(faces, 4);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("face 0 holds vertex 5"), std::string::npos)
      << bad.status();
  faces << 0, 1, 2;
  auto isolated = LaplaceTopology::Create(faces, 4);
  ASSERT_FALSE(isolated.ok());
  EXPECT_NE(isolated.status().message().find("vertex 3 is in no face"), std::string::npos);
  auto ok = LaplaceTopology::Create(faces, 3);
  ASSERT_TRUE(ok.ok());
  EXPECT_FALSE(LocalCoordinates(*ok, Vertices::Zero(4, 3)).ok());
  // All three vertices on one point: no normal.
  auto degenerate = LocalCoordinates(*ok, Vertices::Zero(3, 3));
  ASSERT_FALSE(degenerate.ok());
  EXPECT_NE(degenerate.status().message().find("degenerate frame"), std::string::npos);
}

TEST(GeodesicTest, FlatGridIsExactAndSphereIsClose) {
  // A flat grid of right triangles: the march's point-source update is exact on planar meshes.
  const int k = 21;
  TriMesh grid;
  grid.vertices.resize(k * k, 3);
  for (int r = 0; r < k; ++r)
    for (int c = 0; c < k; ++c) grid.vertices.row(r * k + c) << c * 0.1, r * 0.1, 0;
  grid.faces.resize(2 * (k - 1) * (k - 1), 3);
  int f = 0;
  for (int r = 0; r + 1 < k; ++r)
    for (int c = 0; c + 1 < k; ++c) {
      const int a = r * k + c;
      grid.faces.row(f++) << a, a + 1, a + k + 1;
      grid.faces.row(f++) << a, a + k + 1, a + k;
    }
  const int centre = (k / 2) * k + k / 2;
  auto d = GeodesicDistances(grid, centre);
  ASSERT_TRUE(d.ok()) << d.status();
  double flat_error = 0;
  for (int i = 0; i < grid.NumVertices(); ++i)
    flat_error = std::max(
        flat_error, std::abs((*d)[i] - (grid.vertices.row(i) - grid.vertices.row(centre)).norm()));
  EXPECT_LT(flat_error, 1e-9);

  // On a sphere of radius 1 the distance is the angle; the error shrinks with the edges.
  double errors[2];
  int step = 0;
  for (const int segments : {32, 96}) {
    const TriMesh s = UvSphere(Eigen::Vector3d::Zero(), 1.0, segments, segments / 2);
    const int source = s.NumVertices() / 2 + 3;  // near the equator
    auto g = GeodesicDistances(s, source);
    ASSERT_TRUE(g.ok());
    const Eigen::Vector3d p = s.vertices.row(source).transpose().normalized();
    double sum = 0;
    for (int i = 0; i < s.NumVertices(); ++i) {
      const Eigen::Vector3d q = s.vertices.row(i).transpose().normalized();
      sum += std::abs((*g)[i] - std::acos(std::clamp(p.dot(q), -1.0, 1.0)));
    }
    errors[step++] = sum / s.NumVertices();
  }
  EXPECT_LT(errors[0], 0.03);  // radians, mean over the sphere
  EXPECT_LT(errors[1], errors[0] / 2);
  EXPECT_FALSE(GeodesicDistances(grid, grid.NumVertices()).ok());
}

TEST(GeodesicTest, MeanDistanceOfASphereAndItsSampledEstimate) {
  // Over a sphere of radius R the mean distance between two points is πR/2.
  const double radius = 0.5;
  const TriMesh s = UvSphere(Eigen::Vector3d::Zero(), radius, 48, 24);
  auto all = MeanGeodesicDistance(s, s.NumVertices());
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(all->sources, s.NumVertices());
  EXPECT_EQ(all->standard_error, 0);
  // The sphere's vertices crowd at the poles, so the vertex mean is not quite the area mean.
  EXPECT_NEAR(all->mean, std::numbers::pi * radius / 2, 0.03 * radius);
  auto sampled = MeanGeodesicDistance(s, 48, 7);
  ASSERT_TRUE(sampled.ok());
  EXPECT_EQ(sampled->sources, 48);
  EXPECT_GT(sampled->standard_error, 0);
  EXPECT_LT(std::abs(sampled->mean - all->mean), 4 * sampled->standard_error + 1e-9);
  EXPECT_LT(sampled->standard_error, 0.01 * all->mean);

  TriMesh two = s;
  two.vertices.conservativeResize(2 * s.NumVertices(), 3);
  two.vertices.bottomRows(s.NumVertices()) = s.vertices.rowwise() + Eigen::RowVector3d(3, 0, 0);
  two.faces.conservativeResize(2 * s.NumFaces(), 3);
  two.faces.bottomRows(s.NumFaces()) = s.faces.array() + s.NumVertices();
  auto split = MeanGeodesicDistance(two, 4);
  ASSERT_FALSE(split.ok());
  EXPECT_NE(split.status().message().find("several components"), std::string::npos);
  EXPECT_FALSE(MeanGeodesicDistance(s, 0).ok());
}

TEST(ReconstructTest, AMeshFromItsOwnCoordinatesUpToARigidMotion) {
  const EllipsoidCase e = MakeEllipsoidCase(0.3, 24);
  const Vertices& x = e.x;
  // Start from the mesh turned, moved and perturbed by 1 cm.
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 0.01);
  Vertices start = Moved(x, RandomRotation(rng), Eigen::Vector3d(0.2, 0.1, -0.4));
  for (Eigen::Index i = 0; i < start.size(); ++i) start.data()[i] += noise(rng);
  auto r = Reconstruct(e.topology, e.omega, start);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_LT(r->fixed_point_energy, r->start_energy);
  EXPECT_LT(r->energy, 1e-3 * r->fixed_point_energy);
  EXPECT_GT(r->lbfgs_iterations, 0);
  EXPECT_LT(RigidlyAlignedMaxError(r->vertices, x), 1e-4);  // metres, on a 0.8 m body
  EXPECT_GT(RigidlyAlignedMaxError(start, x), 1e-2);
}

TEST(ReconstructTest, AShapeTakenOntoATemplateAndScaled) {
  // The ellipsoid's coordinates rebuilt from the sphere: the ellipsoid, scaled back to its size.
  const EllipsoidCase e = MakeEllipsoidCase(0.3, 24);
  const TriMesh& m = e.sphere;
  const Vertices& x = e.x;
  auto scale = MeanGeodesicDistance({x, m.faces}, 32);
  ASSERT_TRUE(scale.ok());
  ReconstructOptions o;
  o.scale = scale->mean;
  o.scale_sources = 32;
  auto r = Reconstruct(e.topology, e.omega, m.vertices, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_NEAR(r->scale_factor, 1.0, 0.05);
  EXPECT_LT(RigidlyAlignedMaxError(r->vertices, x), 0.01 * 0.3);
  EXPECT_GT(RigidlyAlignedMaxError(m.vertices, x), 0.05);

  // Sizes and options are checked.
  EXPECT_FALSE(Reconstruct(e.topology, e.omega.topRows(3), m.vertices).ok());
  ReconstructOptions bad;
  bad.fixed_point_iterations = -1;
  auto refused = Reconstruct(e.topology, e.omega, m.vertices, bad);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("fixed_point_iterations"), std::string::npos);
}

// m samples in D dimensions spread along two axes (standard deviations 3 and 1) plus noise.
Eigen::MatrixXd TwoAxisSamples(int m, int d, double noise, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd x(m, d);
  for (int i = 0; i < m; ++i) {
    const double a = 3 * n(rng), b = n(rng);
    for (int j = 0; j < d; ++j)
      x(i, j) = 0.5 + (j == 0 ? a : 0) + (j == 1 ? b : 0) + noise * n(rng);
  }
  return x;
}

TEST(ShapeSpaceTest, PcaFindsTheAxesAndNormalizesTheWeights) {
  const Eigen::MatrixXd x = TwoAxisSamples(400, 6, 0.0, 1);
  auto s = LearnShapeSpace(x, 10);
  ASSERT_TRUE(s.ok()) << s.status();
  ASSERT_EQ(s->NumComponents(), 2);  // the other axes have no variance
  // Both axes lie in the plane of the first two coordinates, the first nearly along the first.
  for (int k = 0; k < 2; ++k) EXPECT_NEAR(s->axes.col(k).head(2).norm(), 1.0, 1e-9);
  EXPECT_GT(std::abs(s->axes(0, 0)), 0.999);
  EXPECT_NEAR(s->variances[0], 9.0, 1.5);
  EXPECT_NEAR(s->variances[1], 1.0, 0.2);
  EXPECT_NEAR(s->total_variance, s->variances.sum(), 1e-9);
  // Normalized weights have unit variance over the samples; weights map back exactly.
  Eigen::MatrixXd w(x.rows(), 2);
  for (int i = 0; i < x.rows(); ++i) w.row(i) = s->Weights(x.row(i).transpose(), 2).transpose();
  for (int k = 0; k < 2; ++k)
    EXPECT_NEAR((w.col(k).array() - w.col(k).mean()).square().sum() / 399, 1.0, 1e-9);
  EXPECT_LT((s->FromWeights(w.row(7).transpose()) - x.row(7).transpose()).norm(), 1e-9);
  EXPECT_LT((s->Project(x.row(3).transpose(), 2) - x.row(3).transpose()).norm(), 1e-9);
  EXPECT_FALSE(LearnShapeSpace(x.topRows(1), 3).ok());
  EXPECT_FALSE(LearnShapeSpace(x, 0).ok());
}

TEST(ShapeSpaceTest, ProcrustesUndoesRigidMotions) {
  const TriMesh m = UvSphere(Eigen::Vector3d::Zero(), 1.0, 12, 6);
  const Vertices x = Ellipsoid(m);
  std::mt19937_64 rng(9);
  std::vector<Vertices> meshes = {x};
  for (int i = 0; i < 4; ++i)
    meshes.push_back(Moved(x, RandomRotation(rng), Eigen::Vector3d(i, -i, 2.0 * i)));
  auto aligned = GeneralizedProcrustes(meshes);
  ASSERT_TRUE(aligned.ok()) << aligned.status();
  for (const Vertices& a : *aligned) EXPECT_LT((a - x).cwiseAbs().maxCoeff(), 1e-9);
  meshes.push_back(x.topRows(5));
  EXPECT_FALSE(GeneralizedProcrustes(meshes).ok());
}

TEST(ShapeSpaceTest, QualityOfATwoAxisSpace) {
  const Eigen::MatrixXd x = TwoAxisSamples(40, 12, 0.01, 2);
  auto q =
      MeasureQuality(x, RootMeanSquareDistance, {.max_components = 5, .specificity_samples = 50});
  ASSERT_TRUE(q.ok()) << q.status();
  ASSERT_EQ(q->compactness.value.size(), 5u);
  // Two axes hold nearly everything.
  EXPECT_GT(q->compactness.value[0], 0.8);
  EXPECT_GT(q->compactness.value[1], 0.99);
  EXPECT_NEAR(q->compactness.standard_error[1], std::sqrt(2.0 / 40) * q->compactness.value[1],
              1e-12);
  for (int k = 1; k < 5; ++k) EXPECT_GE(q->compactness.value[k], q->compactness.value[k - 1]);
  // A left-out sample is described to its noise by two axes, not by one.
  EXPECT_GT(q->generalization.value[0], 5 * q->generalization.value[1]);
  EXPECT_LT(q->generalization.value[1], 0.02);
  EXPECT_GT(q->generalization.standard_error[0], 0);
  // Random shapes of the space lie near the samples; more axes, farther.
  for (int k = 0; k < 5; ++k) EXPECT_GT(q->specificity.value[k], 0);
  EXPECT_LT(q->specificity.value[1], 1.0);
  EXPECT_FALSE(MeasureQuality(x.topRows(2), RootMeanSquareDistance).ok());
}

}  // namespace
}  // namespace scape
