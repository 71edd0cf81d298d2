#include "core/databases/procedural_body.h"

#include <numbers>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/body/human_skeleton.h"
#include "core/geometry/level_of_detail.h"
#include "core/geometry/mesh_ops.h"
#include "core/geometry/remesh.h"

namespace scape {
namespace {

constexpr double kDeg = std::numbers::pi / 180;

// The default-size generator, built once for the suite (a few seconds).
class ProceduralBody : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto g = ProceduralBodyGenerator::Create();
    ASSERT_TRUE(g.ok()) << g.status();
    gen_ = new ProceduralBodyGenerator(std::move(*g));
  }
  static void TearDownTestSuite() {
    delete gen_;
    gen_ = nullptr;
  }
  static const ProceduralBodyGenerator& gen() { return *gen_; }
  static const Database& tmpl() { return gen_->Template(); }

  static double Height(const Vertices& v) { return v.col(2).maxCoeff() - v.col(2).minCoeff(); }
  static double Volume(const Vertices& v) {
    return SignedVolume(TriMesh{v, tmpl().template_mesh.faces});
  }

  static ProceduralBodyGenerator* gen_;
};
ProceduralBodyGenerator* ProceduralBody::gen_ = nullptr;

TEST_F(ProceduralBody, TemplateIsAClosedGenusZeroBodyOfTheScapeSize) {
  const TriMesh& m = tmpl().template_mesh;
  EXPECT_TRUE(CheckClosedManifold(m).ok()) << CheckClosedManifold(m);
  EXPECT_EQ(ConnectedComponents(m.faces, m.NumVertices()).count, 1);
  EXPECT_EQ(EulerCharacteristic(m), 2);  // a sphere's topology: no handles between limbs and torso
  EXPECT_NEAR(m.NumVertices(), 12500, 0.05 * 12500);
  const MeshQuality q = MeasureMeshQuality(m);
  EXPECT_GT(q.mean_min_angle_deg, 40.0);
  EXPECT_LT(q.frac_below_20deg, 0.01);
  EXPECT_GT(q.min_angle_deg, 5.0);  // no slivers
  // Standing on z = 0, 1.75 m tall, centred, facing +Y with the arms along ±X.
  EXPECT_NEAR(m.vertices.col(2).minCoeff(), 0.0, 0.01);
  EXPECT_NEAR(Height(m.vertices), 1.75, 0.02);
  EXPECT_GT(m.vertices.col(0).maxCoeff(), 0.9);
  EXPECT_LT(m.vertices.col(0).minCoeff(), -0.9);
  EXPECT_GT(SignedVolume(m), 0.055);  // an adult of ~60–80 kg
  EXPECT_LT(SignedVolume(m), 0.09);
}

TEST_F(ProceduralBody, LowDetailBodyKeepsTheTopology) {
  const TriMesh& m = tmpl().template_mesh;
  auto lod = MakeLevelOfDetail(m, 4000);
  ASSERT_TRUE(lod.ok()) << lod.status();
  Vertices v;
  lod->Apply(m.vertices, &v);
  const TriMesh c{v, lod->faces};
  EXPECT_TRUE(CheckClosedManifold(c).ok());
  EXPECT_EQ(EulerCharacteristic(c), 2);
  EXPECT_NEAR(c.NumFaces(), 4000, 600);
  EXPECT_NEAR(SignedVolume(c), SignedVolume(m), 0.05 * SignedVolume(m));
}

TEST_F(ProceduralBody, PartsAreAnatomicalAndWeightsSmooth) {
  const Database& t = tmpl();
  const TriMesh& m = t.template_mesh;
  std::vector<Eigen::Vector3d> centroid(kNumHumanParts, Eigen::Vector3d::Zero());
  std::vector<int> count(kNumHumanParts, 0);
  for (int k = 0; k < m.NumFaces(); ++k) {
    const int p = t.face_part[k];
    centroid[p] += (m.vertices.row(m.faces(k, 0)) + m.vertices.row(m.faces(k, 1)) +
                    m.vertices.row(m.faces(k, 2)))
                       .transpose() /
                   3;
    ++count[p];
  }
  for (int p = 0; p < kNumHumanParts; ++p) {
    ASSERT_GT(count[p], 50) << t.joints[p].name;
    centroid[p] /= count[p];
  }
  EXPECT_GT(centroid[kHead].z(), centroid[kChest].z());
  EXPECT_GT(centroid[kChest].z(), centroid[kPelvis].z());
  EXPECT_GT(centroid[kPelvis].z(), centroid[kLeftThigh].z());
  EXPECT_GT(centroid[kLeftThigh].z(), centroid[kLeftShin].z());
  EXPECT_GT(centroid[kLeftShin].z(), centroid[kLeftFoot].z());
  EXPECT_LT(centroid[kLeftHand].x(), centroid[kLeftForearm].x());  // the left is −X
  EXPECT_LT(centroid[kLeftForearm].x(), centroid[kLeftUpperArm].x());
  EXPECT_GT(centroid[kRightHand].x(), 0.75);
  EXPECT_GT(centroid[kLeftFoot].y(), 0.0);  // feet point forward
  // Weights: rows sum to 1, and blend only near part boundaries.
  const auto& w = t.skin_weights;
  int blended = 0;
  for (int v = 0; v < w.rows(); ++v) {
    EXPECT_NEAR(w.row(v).sum(), 1.0, 1e-9);
    if (w.row(v).nonZeros() > 1) ++blended;
  }
  EXPECT_GT(blended, w.rows() / 10);
  EXPECT_LT(blended, 0.6 * w.rows());
}

TEST_F(ProceduralBody, FactorsChangeTheBodyAsNamed) {
  const ProceduralSubject base = gen().MakeSubject(BodyShapeFactors{});
  EXPECT_LT((base.rest - tmpl().template_mesh.vertices).cwiseAbs().maxCoeff(), 1e-12);
  BodyShapeFactors tall;
  tall.stature = 1.1;
  const ProceduralSubject t = gen().MakeSubject(tall);
  EXPECT_NEAR(Height(t.rest) / Height(base.rest), 1.1, 0.02);
  BodyShapeFactors heavy;
  heavy.mass = 1.25;
  EXPECT_GT(Volume(gen().MakeSubject(heavy).rest), 1.3 * Volume(base.rest));
  BodyShapeFactors long_legs;
  long_legs.leg_length = 1.1;
  const ProceduralSubject l = gen().MakeSubject(long_legs);
  EXPECT_NEAR(l.joints[kLeftThigh].rest_position.z() / base.joints[kLeftThigh].rest_position.z(),
              1.1, 1e-9);
  EXPECT_NEAR(l.rest.col(2).minCoeff(), base.rest.col(2).minCoeff(), 0.01);  // still on the floor
  BodyShapeFactors wide;
  wide.shoulder_width = 1.1;
  EXPECT_GT(gen().MakeSubject(wide).joints[kRightUpperArm].rest_position.x(),
            1.05 * base.joints[kRightUpperArm].rest_position.x());
  BodyShapeFactors female;
  female.female = 1.0;
  const ProceduralSubject f = gen().MakeSubject(female);
  double chest_front_f = -1, chest_front_m = -1;
  for (int v = 0; v < f.rest.rows(); ++v) {
    if (std::abs(base.rest(v, 2) - 1.25) < 0.05 && std::abs(base.rest(v, 0)) < 0.15) {
      chest_front_f = std::max(chest_front_f, f.rest(v, 1));
      chest_front_m = std::max(chest_front_m, base.rest(v, 1));
    }
  }
  EXPECT_GT(chest_front_f, chest_front_m + 0.015);  // breasts
}

TEST_F(ProceduralBody, SampledPopulationIsPlausibleAndDeterministic) {
  std::mt19937_64 a(5), b(5);
  std::vector<double> heights;
  for (int i = 0; i < 200; ++i) {
    const BodyShapeFactors fa = gen().SampleFactors(a), fb = gen().SampleFactors(b);
    EXPECT_EQ(fa.stature, fb.stature);
    EXPECT_EQ(fa.waist_girth, fb.waist_girth);
    heights.push_back(1.75 * fa.stature);
  }
  std::sort(heights.begin(), heights.end());
  EXPECT_GT(heights.front(), 1.40);
  EXPECT_LT(heights.back(), 2.05);
  EXPECT_GT(heights.back() - heights.front(), 0.25);
}

TEST_F(ProceduralBody, PoseSkinsAndAddsNonRigidDeformation) {
  const ProceduralSubject s = gen().MakeSubject(BodyShapeFactors{});
  const Skeleton skel = *Skeleton::Create(s.joints);
  BodyParams p;
  p.body_pose = Eigen::VectorXd::Zero(skel.NumPoseDofs());
  EXPECT_LT((gen().Pose(s, p) - s.rest).cwiseAbs().maxCoeff(), 1e-12);

  // Left elbow flexed 90°: the left hand moves forward, the right leg does not move at all.
  const int elbow = skel.DofOffset(kLeftForearm);
  p.body_pose[elbow] = -90 * kDeg;
  const Vertices bent = gen().Pose(s, p);
  const auto& w = tmpl().skin_weights;
  double hand_dy = 0, biceps_out = 0, biceps_rigid = 0;
  int hands = 0;
  const Eigen::Vector3d shoulder = s.joints[kLeftUpperArm].rest_position;
  for (int v = 0; v < bent.rows(); ++v) {
    if (w.coeff(v, kLeftHand) > 0.99) {
      hand_dy += bent(v, 1) - s.rest(v, 1);
      ++hands;
    }
    if (w.coeff(v, kRightShin) > 0 || w.coeff(v, kRightFoot) > 0) {
      EXPECT_LT((bent.row(v) - s.rest.row(v)).norm(), 1e-12);
    }
    // Biceps: front of the mid upper arm pushes out from the bone axis (±X through the shoulder).
    const Eigen::Vector3d r = s.rest.row(v).transpose();
    if (w.coeff(v, kLeftUpperArm) > 0.99 && std::abs(r.x() + 0.35) < 0.03 && r.y() > 0.03) {
      const Eigen::Vector3d d = bent.row(v).transpose() - shoulder;
      const Eigen::Vector3d d0 = r - shoulder;
      biceps_out = std::max(biceps_out, std::hypot(d.y(), d.z()) - std::hypot(d0.y(), d0.z()));
      biceps_rigid = std::max(biceps_rigid, std::abs((d - d0).x()));
    }
  }
  ASSERT_GT(hands, 20);
  EXPECT_GT(hand_dy / hands, 0.2);  // forearm + hand swing forward by ~25 cm
  EXPECT_GT(biceps_out, 0.008);     // the muscle bulges by about a centimetre
}

TEST_F(ProceduralBody, PoseListCoversTheFamiliesWithinLimits) {
  const Skeleton skel = *Skeleton::Create(tmpl().joints);
  std::mt19937_64 rng(2);
  Eigen::VectorXd range = Eigen::VectorXd::Zero(skel.NumPoseDofs());
  Eigen::VectorXd lo = range, hi = range;
  for (int i = 0; i < 80; ++i) {
    const BodyParams p = gen().SamplePose(i, rng);
    ASSERT_EQ(p.body_pose.size(), skel.NumPoseDofs());
    Eigen::VectorXd clamped = p.body_pose;
    skel.ClampToLimits(&clamped);
    EXPECT_EQ(clamped, p.body_pose) << "pose " << i << " outside the joint limits";
    lo = lo.cwiseMin(p.body_pose);
    hi = hi.cwiseMax(p.body_pose);
  }
  // Every DOF moves somewhere in the list; knees bend past 100°.
  for (int d = 0; d < skel.NumPoseDofs(); ++d)
    EXPECT_GT(hi[d] - lo[d], 10 * kDeg) << skel.DofName(d);
  EXPECT_LT(lo[skel.DofOffset(kLeftShin)], -100 * kDeg);
}

TEST(ProceduralDatabase, HasThePoseAndShapeSetsAndIsDeterministic) {
  ProceduralBodyOptions o;
  o.target_vertices = 2500;
  o.cell_size = 0.014;
  o.pose_count = 72;
  o.shape_subjects = 100;
  auto a = MakeProceduralDatabase(o);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_TRUE(a->Validate().ok());
  EXPECT_EQ(a->MeshesOf(DatabaseSet::kPose).size(), 72u);
  EXPECT_EQ(a->MeshesOf(DatabaseSet::kShape).size(), 100u);
  for (int i : a->MeshesOf(DatabaseSet::kPose)) {
    EXPECT_TRUE(a->meshes[i].params.has_value());
    EXPECT_EQ(a->meshes[i].subject, "template");
  }
  const DatabaseMesh& s = a->meshes[a->MeshesOf(DatabaseSet::kShape)[3]];
  EXPECT_GT(s.measurements.at("height"), 1.4);
  EXPECT_GT(s.measurements.at("mass"), 35.0);
  auto b = MakeProceduralDatabase(o);
  ASSERT_TRUE(b.ok());
  ASSERT_EQ(a->meshes.size(), b->meshes.size());
  EXPECT_EQ(a->template_mesh.faces, b->template_mesh.faces);
  for (size_t i = 0; i < a->meshes.size(); ++i)
    EXPECT_EQ(a->meshes[i].vertices, b->meshes[i].vertices);
  o.seed = 2;
  auto c = MakeProceduralDatabase(o);
  ASSERT_TRUE(c.ok());
  EXPECT_NE(a->meshes.back().vertices, c->meshes.back().vertices);

  o.pose_count = 0;
  EXPECT_FALSE(MakeProceduralDatabase(o).ok());
}

}  // namespace
}  // namespace scape
