#include "core/register/consensus_registration.h"

#include <cmath>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/geometry/primitives.h"
#include "core/geometry/remesh.h"
#include "core/register/surface_index.h"

namespace scape {
namespace {

using ::testing::HasSubstr;
using Vec3 = Eigen::Vector3d;

// A "subject" (stretch along x) in a "posture" (its top bent over to +y by `bend`).
Vec3 Pose(const Vec3& p, double stretch, double bend) {
  Vec3 q(stretch * p.x(), p.y() / std::sqrt(stretch), p.z());
  q.y() += bend * (p.z() + 1) * (p.z() + 1) / 4;
  return q;
}

Vertices Posed(const Vertices& v, double stretch, double bend) {
  Vertices out(v.rows(), 3);
  for (int i = 0; i < v.rows(); ++i)
    out.row(i) = Pose(v.row(i).transpose(), stretch, bend).transpose();
  return out;
}

// Two databases of the unit sphere in two topologies: sources a UV sphere (one subject, three
// postures), targets a remeshed sphere bound to the UV sphere's surface (another subject, four
// postures, two of them the sources'), with the truth of where each source vertex lies on each
// target.
class ConsensusTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const TriMesh sphere = UvSphere(Vec3::Zero(), 1.0, 40, 21);
    sources_.faces = sphere.faces;
    for (double bend : {0.0, 0.35, 0.7})
      sources_.scans.push_back(Posed(sphere.vertices, 1.0, bend));
    RemeshOptions ro;
    ro.target_edge_length = 0.12;
    ro.iterations = 5;
    const TriMesh other = IsotropicRemesh(sphere, ro).value();
    ASSERT_NE(other.NumVertices(), sphere.NumVertices());
    const SurfaceIndex on_sphere =
        SurfaceIndex::Build(TargetSurface{sphere.vertices, {}, sphere.faces}, "sphere").value();
    SurfacePoints binding;
    binding.face.resize(other.NumVertices());
    binding.barycentric.resize(other.NumVertices(), 3);
    for (int j = 0; j < other.NumVertices(); ++j) {
      SurfaceMatch m;
      on_sphere.Closest(other.vertices.row(j).transpose(), Vec3::UnitZ(), -2, &m, 16);
      binding.face[j] = m.face;
      binding.barycentric.row(j) = m.barycentric.transpose();
    }
    targets_.faces = other.faces;
    for (double bend : {0.0, 0.7, 0.2, 0.55}) {
      const Vertices posed = Posed(sphere.vertices, 1.05, bend);
      targets_.scans.push_back(binding.On(posed, sphere.faces));
      const SurfaceIndex t =
          SurfaceIndex::Build(TargetSurface{targets_.scans.back(), {}, other.faces}, "t").value();
      Vertices truth(posed.rows(), 3);
      for (int i = 0; i < posed.rows(); ++i) {
        SurfaceMatch m;
        t.Closest(posed.row(i).transpose(), Vec3::UnitZ(), -2, &m, 16);
        truth.row(i) = m.point.transpose();
      }
      truths_.push_back(truth);
      Vertices marks(6, 3);
      for (int l = 0; l < 6; ++l) marks.row(l) = posed.row(Markers(sphere)[l]);
      target_markers_.push_back(marks);
    }
    markers_ = Markers(sphere);
  }

  // The source vertices nearest the six axis extremes.
  static std::vector<int> Markers(const TriMesh& sphere) {
    std::vector<int> out;
    for (const Vec3& axis : std::vector<Vec3>{Vec3::UnitX(), -Vec3::UnitX(), Vec3::UnitY(),
                                              -Vec3::UnitY(), Vec3::UnitZ(), -Vec3::UnitZ()}) {
      int best = 0;
      for (int i = 0; i < sphere.NumVertices(); ++i)
        if ((sphere.vertices.row(i).transpose() - axis).norm() <
            (sphere.vertices.row(best).transpose() - axis).norm())
          best = i;
      out.push_back(best);
    }
    return out;
  }

  double MeanError(const SurfacePoints& c, int t) const {
    return (c.On(targets_.scans[t], targets_.faces) - truths_[t]).rowwise().norm().mean();
  }

  ScanSet sources_, targets_;
  std::vector<Vertices> truths_, target_markers_;
  std::vector<int> markers_;
};

TEST_F(ConsensusTest, OneCorrespondenceForAllPosturesBeatsThePairs) {
  ConsensusOptions o;
  o.registration.threads = 2;
  auto r = RegisterWithConsensus(sources_, targets_, markers_, target_markers_, o);
  ASSERT_TRUE(r.ok()) << r.status();
  // κ: the targets in the sources' postures find them.
  EXPECT_EQ(r->kappa[0], 0);
  EXPECT_EQ(r->kappa[1], 2);
  ASSERT_EQ(r->used.size(), 4u);
  EXPECT_EQ(r->omega.rows(), sources_.scans[0].rows());
  EXPECT_LE(r->omega.maxCoeff(), 1.0 + 1e-12);
  EXPECT_GE(r->omega.minCoeff(), 0.0);
  double pairwise = 0, consensus = 0;
  for (int t = 0; t < 4; ++t) {
    pairwise += MeanError(r->pairwise[t], t) / 4;
    consensus += MeanError(r->consensus, t) / 4;
  }
  EXPECT_LT(consensus, pairwise);
  // (On this sphere the subjects' difference, not the posture, leaves most of the error: 1.31
  // against 1.37 cm. The MakeHuman bodies of `scape bench register` show the posture's share.)
  EXPECT_LT(consensus, 0.02) << "pairwise " << pairwise;
  // The portion: only the best half of the pairs in the joint fit, the correspondence still holds
  // for every target.
  o.portion = 0.5;
  auto half = RegisterWithConsensus(sources_, targets_, markers_, target_markers_, o);
  ASSERT_TRUE(half.ok()) << half.status();
  EXPECT_EQ(half->used.size(), 2u);
  double half_error = 0;
  for (int t = 0; t < 4; ++t) half_error += MeanError(half->consensus, t) / 4;
  EXPECT_LT(half_error, pairwise);
}

TEST_F(ConsensusTest, BadDatabasesGetAClearError) {
  ScanSet broken = targets_;
  broken.scans[2] = broken.scans[2].topRows(10).eval();
  auto r = RegisterWithConsensus(sources_, broken, markers_, target_markers_, {});
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(std::string(r.status().message()), HasSubstr("not in inner correspondence"));
  std::vector<Vertices> short_markers = target_markers_;
  short_markers[1] = short_markers[1].topRows(3).eval();
  r = RegisterWithConsensus(sources_, targets_, markers_, short_markers, {});
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(std::string(r.status().message()), HasSubstr("target 1"));
  ConsensusOptions bad;
  bad.portion = 0;
  EXPECT_FALSE(RegisterWithConsensus(sources_, targets_, markers_, target_markers_, bad).ok());
}

}  // namespace
}  // namespace scape
