// The database-level pieces of the posture-invariant analysis (core/analysis/shape_analysis.h).

#include "core/analysis/shape_analysis.h"

#include <cmath>
#include <numbers>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "core/geometry/mesh_ops.h"
#include "core/geometry/primitives.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

Vertices Moved(const Vertices& v, const Eigen::Matrix3d& r, const Eigen::Vector3d& t) {
  return (v * r.transpose()).rowwise() + t.transpose();
}

// The sphere's vertices stretched along x by `sx` and along z by `sz`.
Vertices Stretched(const TriMesh& sphere, double sx, double sz) {
  Vertices v = sphere.vertices;
  v.col(0) *= sx;
  v.col(2) *= sz;
  return v;
}

double AlignedMax(const Vertices& a, const Vertices& b) {
  return (AlignedOnto(a, b) - b).rowwise().norm().maxCoeff();
}

TEST(ShapeFeaturesTest, RigidMotionsChangeNeitherSpaceAndBadInputIsNamed) {
  const TriMesh sphere = UvSphere(Eigen::Vector3d::Zero(), 0.5, 16, 8);
  const auto topology = LaplaceTopology::Create(sphere.faces, sphere.NumVertices()).value();
  const Vertices x = Stretched(sphere, 1.3, 0.8);
  const Eigen::Matrix3d r = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).matrix();
  std::vector<Vertices> meshes = {x, Moved(x, r, Eigen::Vector3d(1, -2, 0.5)),
                                  Stretched(sphere, 1.0, 1.2)};
  auto f = ComputeShapeFeatures(topology, meshes, {"a", "b", "c"}, {.scale_sources = 4});
  ASSERT_TRUE(f.ok()) << f.status();
  ASSERT_EQ(f->local.rows(), 3);
  ASSERT_EQ(f->local.cols(), 3 * sphere.NumVertices() + 1);
  EXPECT_LT((f->local.row(0) - f->local.row(1)).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((f->standard.row(0) - f->standard.row(1)).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_GT((f->local.row(0) - f->local.row(2)).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_NEAR(FeatureScale(f->local.row(0).transpose()), f->scales[0].mean, 0);
  EXPECT_LT(
      (FeatureOffsets(f->local.row(2).transpose()) - LocalCoordinates(topology, meshes[2]).value())
          .cwiseAbs()
          .maxCoeff(),
      1e-12);

  const auto error = [&](std::vector<Vertices> m) {
    return ComputeShapeFeatures(topology, m, {"a", "b", "c"}).status();
  };
  EXPECT_THAT(error({x, x}).message(), HasSubstr("at least 3 meshes"));
  std::vector<Vertices> bad = meshes;
  bad[1] = x.topRows(10);
  EXPECT_THAT(error(bad).message(), HasSubstr("b: 10 vertices"));
  bad = meshes;
  bad[2](5, 1) = std::nan("");
  EXPECT_THAT(error(bad).message(), HasSubstr("c: a vertex is not finite"));
  // An open mesh (a face removed) is no closed manifold.
  const auto open =
      LaplaceTopology::Create(sphere.faces.topRows(sphere.NumFaces() - 1), sphere.NumVertices());
  ASSERT_TRUE(open.ok());
  const auto s = ComputeShapeFeatures(*open, meshes, {"a", "b", "c"});
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.status().message(), HasSubstr("a: "));
}

// Rows of one subject differ by "posture" noise along axes of their own; subjects differ along
// others. The spread ratio is small when the space's first axes are the subjects', large when
// the postures dominate them.
TEST(PostureSpreadRatioTest, WithinOverBetweenSubjects) {
  std::mt19937_64 rng(4);
  std::normal_distribution<double> n(0.0, 1.0);
  const auto samples = [&](double subject_sd, double posture_sd, std::vector<int>* subject) {
    Eigen::MatrixXd x(60, 6);
    subject->clear();
    for (int s = 0; s < 20; ++s) {
      const double a = subject_sd * n(rng), b = subject_sd * n(rng);
      for (int p = 0; p < 3; ++p) {
        x.row(3 * s + p) << a, b, posture_sd * n(rng), posture_sd * n(rng), 0.01 * n(rng),
            0.01 * n(rng);
        subject->push_back(s);
      }
    }
    return x;
  };
  std::vector<int> subject;
  const Eigen::MatrixXd shape_led = samples(1.0, 0.05, &subject);
  auto space = LearnShapeSpace(shape_led, 2);
  ASSERT_TRUE(space.ok());
  auto low = PostureSpreadRatio(*space, shape_led, subject, 2);
  ASSERT_TRUE(low.ok()) << low.status();
  EXPECT_LT(*low, 0.05);
  const Eigen::MatrixXd posture_led = samples(0.05, 1.0, &subject);
  space = LearnShapeSpace(posture_led, 2);
  auto high = PostureSpreadRatio(*space, posture_led, subject, 2);
  ASSERT_TRUE(high.ok()) << high.status();
  EXPECT_GT(*high, 1);
  // A subject seen once has no spread of its own.
  subject[0] = 99;
  EXPECT_THAT(PostureSpreadRatio(*space, posture_led, subject, 2).status().message(),
              HasSubstr("subject 99 has one posture"));
}

TEST(ShapeAnalysisTest, ComponentsForAFraction) {
  QualityCurve c;
  c.value = {0.5, 0.9, 0.96, 0.99};
  EXPECT_EQ(ComponentsFor(c, 0.95), 3);
  EXPECT_EQ(ComponentsFor(c, 0.5), 1);
  EXPECT_EQ(ComponentsFor(c, 0.999), 5);
}

// Two parts: the child's vertices turned by 30° about the joint, the whole turned as well; only
// the relative turn counts.
TEST(ShapeAnalysisTest, PostureChangeIsTheRelativeTurnOfAPart) {
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-1, 1);
  Vertices a(40, 3);
  std::vector<int> part(40);
  for (int v = 0; v < 40; ++v) {
    a.row(v) << u(rng), u(rng), u(rng);
    part[v] = v < 20 ? 0 : 1;
    if (part[v] == 1) a(v, 0) += 3;
  }
  const Eigen::Matrix3d turn =
      Eigen::AngleAxisd(std::numbers::pi / 6, Eigen::Vector3d::UnitZ()).matrix();
  const Eigen::Matrix3d whole =
      Eigen::AngleAxisd(0.9, Eigen::Vector3d(1, 1, 0).normalized()).matrix();
  Vertices b = a;
  for (int v = 20; v < 40; ++v) b.row(v) = (turn * a.row(v).transpose()).transpose();
  b = Moved(b, whole, Eigen::Vector3d(1, 2, 3));
  const std::vector<double> deg = PostureChangeDeg(a, b, part, {-1, 0});
  ASSERT_EQ(deg.size(), 2u);
  EXPECT_EQ(deg[0], 0);
  EXPECT_NEAR(deg[1], 30, 1e-6);
  // Vertex parts from the faces' votes.
  const Faces faces = (Faces(3, 3) << 0, 1, 2, 0, 2, 3, 2, 3, 4).finished();
  EXPECT_EQ(VertexParts(faces, {7, 7, 8}, 5), (std::vector<int>{7, 7, 7, 7, 8}));
}

TEST(ShapeAnalysisTest, ClassicalMdsKeepsTheDistances) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::MatrixXd flat(12, 2);
  for (int i = 0; i < 12; ++i) flat.row(i) << 3 * u(rng), u(rng);
  // The plane embedded in 5 dimensions, turned and moved.
  Eigen::MatrixXd basis = Eigen::MatrixXd::Random(5, 5).householderQr().householderQ();
  const Eigen::MatrixXd x =
      (flat * basis.leftCols(2).transpose()).rowwise() + Eigen::RowVectorXd::Constant(5, 4.0);
  const Eigen::MatrixXd y = ClassicalMds(x, 2);
  ASSERT_EQ(y.rows(), 12);
  for (int i = 0; i < 12; ++i)
    for (int j = 0; j < 12; ++j)
      EXPECT_NEAR((y.row(i) - y.row(j)).norm(), (flat.row(i) - flat.row(j)).norm(), 1e-9);
}

// One subject in three "postures" (its stretched sphere turned three ways): its shape rebuilt on
// the round sphere; a sample of a space projected onto it and rebuilt.
TEST(ShapeAnalysisTest, SubjectShapeAndProjection) {
  const TriMesh sphere = UvSphere(Eigen::Vector3d::Zero(), 0.5, 16, 8);
  const auto topology = LaplaceTopology::Create(sphere.faces, sphere.NumVertices()).value();
  const Vertices x = Stretched(sphere, 1.3, 0.8);
  std::vector<Vertices> postures;
  for (int p = 0; p < 3; ++p)
    postures.push_back(Moved(x, Eigen::AngleAxisd(0.5 * p, Eigen::Vector3d::UnitY()).matrix(),
                             Eigen::Vector3d(p, 0, 0)));
  ReconstructOptions o;
  o.lbfgs_iterations = 100;
  o.scale_sources = 8;
  auto shape = PostureInvariantShape(topology, postures, sphere.vertices, true, true, o);
  ASSERT_TRUE(shape.ok()) << shape.status();
  EXPECT_LT(AlignedMax(shape->vertices, x), 0.01);
  ASSERT_EQ(shape->each.size(), 3u);
  for (const Vertices& e : shape->each) EXPECT_LT(AlignedMax(e, shape->vertices), 0.005);

  std::vector<Vertices> family;
  for (int k = 0; k < 6; ++k) family.push_back(Stretched(sphere, 1.0 + 0.1 * k, 1.1 - 0.05 * k));
  const auto f = ComputeShapeFeatures(topology, family, {}, {.scale_sources = 8}).value();
  const auto space = LearnShapeSpace(f.local, 5).value();
  auto projected = ProjectOntoSpace(space, topology, family[4], 5, sphere.vertices, o);
  ASSERT_TRUE(projected.ok()) << projected.status();
  EXPECT_LT(AlignedMax(*projected, family[4]), 0.01);
  EXPECT_THAT(ProjectOntoSpace(space, topology, family[4].topRows(5), 5, sphere.vertices, o)
                  .status()
                  .message(),
              HasSubstr("vertices"));
  EXPECT_FALSE(PostureInvariantShape(topology, {}, sphere.vertices, false, true, o).ok());
}

}  // namespace
}  // namespace scape
