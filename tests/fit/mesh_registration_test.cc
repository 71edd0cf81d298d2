#include "core/fit/mesh_registration.h"

#include <cmath>
#include <limits>
#include <memory>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/databases/tube_model.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

class MeshRegistrationTest : public ::testing::Test {
 protected:
  void SetUp() override {
    TubeModelOptions o;
    o.rings = 30;
    o.segments = 16;
    o.parts = 3;
    o.betas = 3;
    model_ = std::make_shared<const ScapeModel>(MakeTubeModel(o).value());
    synth_ = Synthesizer::Create(model_).value();
    truth_.transl = Eigen::Vector3d(0.12, -0.07, 0.03);
    truth_.global_orient = Eigen::Vector3d(0.05, -0.1, 0.6);
    truth_.body_pose = Eigen::VectorXd::Zero(model_->skeleton.NumPoseDofs());
    truth_.body_pose[0] = 0.35;
    truth_.body_pose[2] = -0.2;
    truth_.body_pose[4] = -0.25;
    truth_.betas = Eigen::Vector3d(0.8, -0.5, 0.6);
    rest_.body_pose = Eigen::VectorXd::Zero(model_->skeleton.NumPoseDofs());
  }

  Vertices Body(const BodyParams& p) const {
    BodyMesh m;
    EXPECT_TRUE(synth_->Synthesize(p, &m).ok());
    return m.vertices;
  }

  std::shared_ptr<const ScapeModel> model_;
  std::unique_ptr<Synthesizer> synth_;
  BodyParams truth_, rest_;
};

TEST_F(MeshRegistrationTest, RecoversTheBodyOfAMeshTheModelMade) {
  MeshRegistrationOptions o;
  o.betas = 3;
  const MeshRegistrationResult r = RegisterToMesh(*synth_, Body(truth_), rest_, o).value();
  EXPECT_GT(r.start_rms_m, 0.05);
  EXPECT_LT(r.rms_m, 1e-6);
  EXPECT_LE(r.mean_m, r.rms_m);
  EXPECT_GE(r.iterations, 2);
  EXPECT_GT(r.syntheses, r.iterations * 15);  // at least a Jacobian (15 columns) per iteration
  EXPECT_LT((r.params.transl - truth_.transl).norm(), 1e-5);
  EXPECT_LT((r.params.global_orient - truth_.global_orient).norm(), 1e-5);
  EXPECT_LT((r.params.body_pose - truth_.body_pose).norm(), 1e-5);
  ASSERT_EQ(r.params.betas.size(), 3);
  EXPECT_LT((r.params.betas - truth_.betas).norm(), 1e-4);
}

TEST_F(MeshRegistrationTest, FewerBetasLeaveAFloorThatMoreOfThemLower) {
  const Vertices target = Body(truth_);
  double last = std::numeric_limits<double>::infinity();
  for (int k = 0; k <= 3; ++k) {
    MeshRegistrationOptions o;
    o.betas = k;
    const MeshRegistrationResult r = RegisterToMesh(*synth_, target, rest_, o).value();
    EXPECT_EQ(r.params.betas.size(), k);
    EXPECT_LT(r.rms_m, r.start_rms_m);
    EXPECT_LT(r.rms_m, last) << k << " betas";
    if (k < 3) {
      EXPECT_GT(r.rms_m, 1e-4) << k << " betas cannot make the truth's shape";
    }
    last = r.rms_m;
  }
  // Betas beyond the model's are not invented.
  MeshRegistrationOptions o;
  o.betas = 10;
  EXPECT_EQ(RegisterToMesh(*synth_, target, rest_, o)->params.betas.size(), 3);
}

TEST_F(MeshRegistrationTest, StaysInsideTheFittersSpace) {
  // The truth bends a joint past its limit and a beta past 3σ: the registration stops at both.
  BodyParams far = truth_;
  const double limit = model_->skeleton.joint(1).dofs[0].max_angle;
  far.body_pose[0] = limit + 0.3;
  far.betas[0] = 4.0;
  MeshRegistrationOptions o;
  o.betas = 3;
  const MeshRegistrationResult r = RegisterToMesh(*synth_, Body(far), rest_, o).value();
  EXPECT_LE(r.params.body_pose[0], limit);
  EXPECT_NEAR(r.params.body_pose[0], limit, 0.05);
  EXPECT_LE(r.params.betas[0], 3.0);
  EXPECT_GT(r.params.betas[0], 2.5);
  EXPECT_GT(r.rms_m, 1e-4);
}

TEST_F(MeshRegistrationTest, GivesTheSameAnswerOnAnyNumberOfThreads) {
  MeshRegistrationOptions one;
  one.betas = 3;
  MeshRegistrationOptions two = one;
  two.threads = 2;
  ForkJoinTeam pool(3);
  const Vertices target = Body(truth_);
  const MeshRegistrationResult a = RegisterToMesh(*synth_, target, rest_, one).value();
  const MeshRegistrationResult b = RegisterToMesh(*synth_, target, rest_, two, &pool).value();
  EXPECT_EQ(a.params.transl, b.params.transl);
  EXPECT_EQ(a.params.body_pose, b.params.body_pose);
  EXPECT_EQ(a.params.betas, b.params.betas);
  EXPECT_EQ(a.rms_m, b.rms_m);
  EXPECT_EQ(a.syntheses, b.syntheses);
}

TEST_F(MeshRegistrationTest, RejectsBadInputNamingIt) {
  const Vertices target = Body(truth_);
  MeshRegistrationOptions o;
  auto s = RegisterToMesh(*synth_, target.topRows(10), rest_, o);
  EXPECT_THAT(s.status().message(), HasSubstr("the target has 10 vertices"));
  Vertices bad = target;
  bad(3, 1) = std::numeric_limits<double>::quiet_NaN();
  s = RegisterToMesh(*synth_, bad, rest_, o);
  EXPECT_THAT(s.status().message(), HasSubstr("non-finite"));
  BodyParams short_pose = rest_;
  short_pose.body_pose.resize(2);
  s = RegisterToMesh(*synth_, target, short_pose, o);
  EXPECT_THAT(s.status().message(), HasSubstr("the start has 2 joint angles"));
  o.iterations = 0;
  s = RegisterToMesh(*synth_, target, rest_, o);
  EXPECT_THAT(s.status().message(), HasSubstr("iterations"));
  o.iterations = 5;
  o.threads = 4;
  ForkJoinTeam small(2);
  s = RegisterToMesh(*synth_, target, rest_, o, &small);
  EXPECT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("RegisterToMesh"));
}

}  // namespace
}  // namespace scape
