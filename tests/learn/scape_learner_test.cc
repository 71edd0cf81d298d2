#include "core/learn/scape_learner.h"

#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/body/rotation.h"
#include "core/body/synthesizer.h"
#include "core/databases/makehuman.h"
#include "core/databases/procedural_body.h"
#include "core/databases/tube_model.h"
#include "tests/testing/test_util.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

// A database synthesized by a known SCAPE model: its pose set is the mean shape in random poses,
// its shape set random betas in the rest pose.
Database FromModel(std::shared_ptr<const ScapeModel> model, int poses, int subjects,
                   uint64_t seed) {
  auto synth = Synthesizer::Create(model).value();
  Database db;
  db.name = "tube";
  db.template_mesh = model->template_mesh;
  db.face_part = model->face_part;
  db.joints = model->skeleton.joints();
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n;
  BodyMesh out;
  for (int i = 0; i < poses + subjects; ++i) {
    BodyParams p;
    p.body_pose = Eigen::VectorXd::Zero(model->skeleton.NumPoseDofs());
    DatabaseMesh m;
    if (i < poses) {
      for (int d = 0; d < p.body_pose.size(); ++d) p.body_pose[d] = 0.35 * n(rng);
      model->skeleton.ClampToLimits(&p.body_pose);
      m.set = DatabaseSet::kPose;
      m.subject = "mean";
      m.params = p;
    } else {
      p.betas = Eigen::VectorXd(model->NumBetas());
      for (int b = 0; b < p.betas.size(); ++b) p.betas[b] = n(rng);
      m.set = DatabaseSet::kShape;
      m.subject = "s" + std::to_string(i);
    }
    EXPECT_TRUE(synth->Synthesize(p, &out).ok());
    m.vertices = out.vertices;
    m.file = "m" + std::to_string(i) + ".ply";
    m.pose = i < poses ? "p" + std::to_string(i) : "rest";
    db.meshes.push_back(m);
  }
  return db;
}

std::shared_ptr<const ScapeModel> Tube() {
  TubeModelOptions o;
  o.rings = 40;
  o.segments = 24;
  o.parts = 4;
  o.betas = 5;
  o.pose_amplitude = 0.08;
  return std::make_shared<const ScapeModel>(MakeTubeModel(o).value());
}

TEST(ScapeLearner, RecoversAKnownModelFromItsOwnMeshes) {
  const auto truth = Tube();
  const Database db = FromModel(truth, 48, 40, 7);
  LearnOptions o;
  o.holdout_every = 6;
  LearnReport report;
  auto model = LearnScapeModel(db, o, &report);
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_TRUE(model->Validate().ok());
  EXPECT_EQ(report.rotation_source, "ground truth");
  EXPECT_EQ(report.pose_meshes_heldout, 8);
  EXPECT_EQ(report.shape_meshes_heldout, 7);
  // Five true shape components: the variance is explained by about five, and reconstruction with
  // them is near exact.
  EXPECT_GE(report.components, 4);
  EXPECT_LE(report.components, 7);
  ASSERT_GE(report.shape_error_by_components_mm.size(), 5u);
  EXPECT_LT(report.shape_error_by_components_mm[4], 0.3);
  EXPECT_LT(report.shape_error_by_components_mm[4], 0.1 * report.shape_error_by_components_mm[0]);
  // The held-out subjects' betas were drawn from N(0, I): projected onto the learned components,
  // in units of each one's stddev, they spread about as much (35 values, whitened by 33 training
  // subjects: 1.31 here; a projection in the wrong norm is off by orders of magnitude).
  ASSERT_GE(report.heldout_shape_coefficient_rms.size(), 5u);
  double sq = 0;
  for (int c = 0; c < 5; ++c) sq += std::pow(report.heldout_shape_coefficient_rms[c], 2) / 5;
  EXPECT_GT(std::sqrt(sq), 0.5);
  EXPECT_LT(std::sqrt(sq), 2.0);
  // Pose deformations: learned Q reproduces held-out poses far better than rigid parts.
  EXPECT_GT(report.baseline_pose_vertex_error_mm, 1.0);
  EXPECT_LT(report.heldout_pose_vertex_error_mm, 0.2 * report.baseline_pose_vertex_error_mm);
  EXPECT_LT(report.heldout_pose_vertex_error_mm, 0.5);
  // Each held-out pose is reported by name; their SCAPE errors average to the summary figure.
  ASSERT_EQ(report.heldout_pose_errors.size(), 8u);
  double sum = 0;
  for (const LearnReport::PoseError& e : report.heldout_pose_errors) {
    EXPECT_FALSE(e.pose.empty());
    EXPECT_LE(e.scape_mm, e.rigid_mm) << e.pose;
    sum += e.scape_mm;
  }
  EXPECT_NEAR(sum / 8, report.heldout_pose_vertex_error_mm, 1e-9);

  // The learned model synthesizes a held-out body like the true one.
  auto learned = Synthesizer::Create(std::make_shared<ScapeModel>(*model)).value();
  auto reference = Synthesizer::Create(truth).value();
  BodyParams p = *db.meshes[1].params;
  BodyMesh a, b;
  ASSERT_TRUE(learned->Synthesize(p, &a).ok());
  ASSERT_TRUE(reference->Synthesize(p, &b).ok());
  const double shift = ((a.vertices - b.vertices).colwise().mean()).norm();
  EXPECT_LT(((a.vertices - b.vertices).rowwise().norm()).mean(), shift + 2e-3);
}

TEST(ScapeLearner, ProcrusteRotationsWorkWithoutGroundTruth) {
  const auto truth = Tube();
  Database db = FromModel(truth, 40, 12, 9);
  for (auto& m : db.meshes) m.params.reset();
  LearnOptions o;
  o.holdout_every = 5;
  LearnReport report;
  auto model = LearnScapeModel(db, o, &report);
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_EQ(report.rotation_source, "procrustes");
  EXPECT_LT(report.heldout_pose_vertex_error_mm, 0.3 * report.baseline_pose_vertex_error_mm);
}

TEST(ScapeLearner, PartRotationsRecoverARigidMotion) {
  const auto truth = Tube();
  Database db = FromModel(truth, 1, 2, 1);
  const Eigen::Matrix3d r = AxisAngleToMatrix(Eigen::Vector3d(0.3, -0.5, 0.9));
  Vertices moved =
      (db.template_mesh.vertices * r.transpose()).rowwise() + Eigen::RowVector3d(1, 2, 3);
  for (const Eigen::Matrix3d& rp : PartRotations(db, moved)) EXPECT_TRUE(rp.isApprox(r, 1e-9));
}

TEST(ScapeLearner, LearnsTheProceduralBody) {
  ProceduralBodyOptions po;
  po.target_vertices = 3000;
  po.cell_size = 0.012;
  po.pose_count = 40;
  po.shape_subjects = 40;
  auto db = MakeProceduralDatabase(po);
  ASSERT_TRUE(db.ok()) << db.status();
  LearnReport report;
  LearnOptions o;
  o.components = 6;
  auto model = LearnScapeModel(*db, o, &report);
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_EQ(model->NumBetas(), 6);
  EXPECT_EQ(report.components, 6);
  EXPECT_GT(report.skinning_pose_vertex_error_mm, 0);
  EXPECT_LT(report.heldout_pose_vertex_error_mm, 0.5 * report.baseline_pose_vertex_error_mm);
  EXPECT_LT(report.heldout_pose_vertex_error_mm, 8.0);
  // More components reconstruct held-out subjects better.
  ASSERT_GE(report.shape_error_by_components_mm.size(), 10u);
  EXPECT_LT(report.shape_error_by_components_mm[9], 0.5 * report.shape_error_by_components_mm[0]);
  EXPECT_GT(report.seconds, 0);
  EXPECT_EQ(model->metadata.at("database"), "procedural");
}

// MakeHuman subjects differ in many small regions (the face by ethnicity, the hands) and in the
// body's build. Shape components in the plain norm of D followed the small triangles; in the norm
// of the edges D makes, the first dozen carry the build.
TEST(ScapeLearner, MakeHumanShapeComponentsCarryTheBuild) {
  const std::string dir = testing::SharedDir() + "/makehuman";
  if (!std::filesystem::exists(dir + "/3dobjs/base.obj"))
    GTEST_SKIP() << "MakeHuman data not found at " << dir;
  MakeHumanOptions mo;
  mo.data_dir = dir;
  mo.pose_count = 24;
  mo.shape_subjects = 72;
  mo.seed = 3;
  auto db = MakeMakeHumanDatabase(mo);
  ASSERT_TRUE(db.ok()) << db.status();
  LearnOptions o;
  o.holdout_every = 6;
  LearnReport report;
  auto model = LearnScapeModel(*db, o, &report);
  ASSERT_TRUE(model.ok()) << model.status();
  const std::vector<double>& by_k = report.shape_error_by_components_mm;
  ASSERT_GE(by_k.size(), 12u);
  // Here: 20.8, 10.7 and 7.6 mm with 1, 6 and 12 components; in the plain norm 20.9, 17.3 and
  // 15.1 mm.
  EXPECT_LT(by_k[5], 0.65 * by_k[0]);
  EXPECT_LT(by_k[11], 0.5 * by_k[0]);
}

TEST(ScapeLearner, RejectsBadOptionsAndDatabases) {
  LearnOptions o;
  o.joints_per_face = 0;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("joints_per_face"));
  o = LearnOptions();
  o.holdout_every = 1;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("holdout_every"));
  o = LearnOptions();
  o.explained_variance = 1.5;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("explained_variance"));

  Database db = FromModel(Tube(), 3, 0, 1);
  auto model = LearnScapeModel(db, LearnOptions());
  ASSERT_FALSE(model.ok());
  EXPECT_THAT(std::string(model.status().message()), HasSubstr("at least 2 shape-set meshes"));
  db = FromModel(Tube(), 0, 4, 1);
  model = LearnScapeModel(db, LearnOptions());
  ASSERT_FALSE(model.ok());
  EXPECT_THAT(std::string(model.status().message()), HasSubstr("no pose-set meshes"));
}

}  // namespace
}  // namespace scape
