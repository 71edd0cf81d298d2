#include "core/fit/body_fitter.h"

#include <limits>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/databases/tube_model.h"
#include "tests/testing/tube_scene.h"

namespace scape {
namespace {

TEST(BodyFitter, ParameterLayoutRoundTrips) {
  const ParameterLayout layout{5, 2, {}};
  BodyParams p;
  p.transl = Eigen::Vector3d(1, 2, 3);
  p.global_orient = Eigen::Vector3d(0.1, 0.2, 0.3);
  p.body_pose = Eigen::VectorXd::LinSpaced(5, -1, 1);
  p.betas = Eigen::Vector2d(0.5, -0.5);
  const BodyParams q = layout.FromVector(layout.ToVector(p));
  EXPECT_EQ(layout.Size(), 13);
  EXPECT_EQ(q.transl, p.transl);
  EXPECT_EQ(q.global_orient, p.global_orient);
  EXPECT_EQ(q.body_pose, p.body_pose);
  EXPECT_EQ(q.betas, p.betas);
}

TEST(BodyFitter, ParameterLayoutBoundsAreTheJointLimitsAndThreeSigmaBetas) {
  TubeModelOptions o;
  o.parts = 3;
  o.betas = 2;
  const ScapeModel m = MakeTubeModel(o).value();
  const ParameterLayout layout{m.skeleton.NumPoseDofs(), 2, {}};
  Eigen::VectorXd lower, upper;
  layout.Bounds(m.skeleton, &lower, &upper);
  ASSERT_EQ(lower.size(), layout.Size());
  ASSERT_EQ(upper.size(), layout.Size());
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(lower[i], -std::numeric_limits<double>::infinity()) << i;
    EXPECT_EQ(upper[i], std::numeric_limits<double>::infinity()) << i;
  }
  for (int j = 1; j < m.skeleton.NumJoints(); ++j) {
    for (size_t k = 0; k < m.skeleton.joint(j).dofs.size(); ++k) {
      const int i = 6 + m.skeleton.DofOffset(j) + static_cast<int>(k);
      EXPECT_EQ(lower[i], m.skeleton.joint(j).dofs[k].min_angle);
      EXPECT_EQ(upper[i], m.skeleton.joint(j).dofs[k].max_angle);
    }
  }
  EXPECT_EQ(lower.tail(2), Eigen::Vector2d(-3, -3));
  EXPECT_EQ(upper.tail(2), Eigen::Vector2d(3, 3));
}

class BodyFitterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    testing::TubeScene scene;
    testing::MakeTubeScene(50, 32, 3, 3, 800, testing::BentTubeTruth, &scene);
    model_ = scene.model;
    rig_ = scene.rig;
    renderer_ = scene.renderer;
    evaluator_ = std::move(scene.evaluator);
    truth_ = scene.truth;
    masks_ = scene.masks;
    ASSERT_TRUE(evaluator_->SetObservations(masks_).ok());
  }

  std::shared_ptr<const ScapeModel> model_;
  CameraRig rig_;
  std::shared_ptr<SilhouetteRenderer> renderer_;
  std::unique_ptr<HypothesisEvaluator> evaluator_;
  BodyParams truth_;
  std::vector<cv::Mat> masks_;
  SkeletonAnatomy anatomy_;  // the tube has no limbs
};

TEST_F(BodyFitterTest, SilhouetteCentreFindsTheBody) {
  const Eigen::Vector3d c = SilhouetteCentre(rig_, masks_).value();
  EXPECT_NEAR(c.x(), 0.08, 0.08);
  EXPECT_NEAR(c.y(), -0.05, 0.08);
  EXPECT_NEAR(c.z(), 0.52, 0.15);
  std::vector<cv::Mat> one(4);
  one[0] = masks_[0];
  EXPECT_FALSE(SilhouetteCentre(rig_, one).ok());
}

TEST_F(BodyFitterTest, RecoversASyntheticFrameFromTheSilhouettesAlone) {
  const Eigen::Vector3d c = SilhouetteCentre(rig_, masks_).value();
  BodyFitOptions o;
  o.search.particles = 150;
  o.search.layers = 16;
  o.search.threads = 2;
  o.betas = 3;
  o.headings = 4;
  o.heading_branches = 2;
  auto fit = FitBody(*evaluator_, anatomy_, o, nullptr, c);
  ASSERT_TRUE(fit.ok()) << fit.status();
  EXPECT_FALSE(fit->stopped);
  // The tube has no limbs: 6 coarse layers per heading hypothesis (4), then the best 2 branches
  // go through the 10 remaining layers (the empty limb stage's layers move to the fine one).
  EXPECT_EQ(fit->evaluations - fit->refine_evaluations, 150 * (4 * 6 + 2 * 10));
  EXPECT_GT(fit->refine_evaluations, 0);
  // The runner-up heading branch is reported for the caller to polish too.
  ASSERT_EQ(fit->alternatives.size(), 1u);
  EXPECT_EQ(fit->alternatives[0].body_pose.size(), fit->params.body_pose.size());
  EXPECT_LE(fit->cost, fit->search_cost);  // the refinement never loses (the prior is ≥ 0)
  ASSERT_EQ(fit->per_view.size(), 4u);
  for (const SilhouetteScore& s : fit->per_view) {
    EXPECT_GT(s.precision, 0.9);
    EXPECT_GT(s.recall, 0.9);
  }
  // The fitted surface lies on the true one: the tube is symmetric about its axis, so the check is
  // the distance from each fitted vertex to the nearest true vertex, not vertex correspondence.
  auto synth = Synthesizer::Create(model_).value();
  BodyMesh fitted, true_body;
  ASSERT_TRUE(synth->Synthesize(fit->params, &fitted).ok());
  ASSERT_TRUE(synth->Synthesize(truth_, &true_body).ok());
  double sum = 0;
  for (int v = 0; v < fitted.vertices.rows(); ++v)
    sum += (true_body.vertices.rowwise() - fitted.vertices.row(v)).rowwise().norm().minCoeff();
  EXPECT_LT(sum / fitted.vertices.rows(), 0.015);
  // Better than where it started, and close to the truth's own cost.
  BodyParams start;
  start.transl = c - model_->skeleton.joint(0).rest_position;
  start.body_pose = Eigen::VectorXd::Zero(model_->skeleton.NumPoseDofs());
  EXPECT_LT(fit->cost, 0.5 * evaluator_->Evaluate(start, {0, false}).value());
  // Tracking: started from the answer, the fit stays there.
  BodyFitOptions track = o;
  track.search.layers = 4;
  auto again = FitBody(*evaluator_, anatomy_, track, &fit->params, c);
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE(again->alternatives.empty());  // a started fit searches one heading
  EXPECT_LE(again->cost, 1.5 * fit->cost + 1e-3);
}

TEST_F(BodyFitterTest, ARefinementGivesUpAfterAStepSizeThatLeavesItAboveItsThreshold) {
  BodyParams start = truth_;
  start.transl.x() += 0.03;
  start.body_pose[0] += 0.2;
  BodyFitOptions o;
  o.refine_only = true;
  o.search.threads = 2;
  o.prior_weight = 0;
  auto full = FitBody(*evaluator_, anatomy_, o, &start, Eigen::Vector3d::Zero());
  ASSERT_TRUE(full.ok()) << full.status();
  // Without a prior the objective is the image cost, evaluated the same way.
  EXPECT_EQ(full->objective, full->cost);
  EXPECT_LT(full->objective, full->search_cost);

  // Above any objective it reaches, the refinement stops after its first step size: one sweep,
  // two evaluations for each searched dimension, and the sweep moved, so 1 to 4 pattern moves
  // along its net step (stretched 1, 2, 4, 8 times while each pays).
  o.refine_give_up_above = 0;
  auto given_up = FitBody(*evaluator_, anatomy_, o, &start, Eigen::Vector3d::Zero());
  ASSERT_TRUE(given_up.ok());
  const int dims = 6 + model_->skeleton.NumPoseDofs() + model_->NumBetas();
  EXPECT_GT(given_up->refine_evaluations, 2 * dims);
  EXPECT_LE(given_up->refine_evaluations, 2 * dims + 4);
  EXPECT_LT(given_up->refine_evaluations, full->refine_evaluations);
  EXPECT_FALSE(given_up->stopped);  // giving up is not running out of time
  EXPECT_LE(given_up->objective, given_up->search_cost);
  EXPECT_GE(given_up->objective, full->objective);

  // A threshold above the start's objective never bites.
  o.refine_give_up_above = 2 * full->search_cost;
  auto kept = FitBody(*evaluator_, anatomy_, o, &start, Eigen::Vector3d::Zero());
  ASSERT_TRUE(kept.ok());
  EXPECT_EQ(kept->refine_evaluations, full->refine_evaluations);
  EXPECT_EQ(kept->params.body_pose, full->params.body_pose);

  // The prior adds to the objective.
  o.refine_give_up_above = std::numeric_limits<double>::infinity();
  o.prior_weight = 1e-3;
  auto with_prior = FitBody(*evaluator_, anatomy_, o, &start, Eigen::Vector3d::Zero());
  ASSERT_TRUE(with_prior.ok());
  EXPECT_GT(with_prior->objective, with_prior->cost);

  // A tight motion prior about the start's joint angles holds them there; without it they move.
  const double moved = (full->params.body_pose - start.body_pose).cwiseAbs().maxCoeff();
  EXPECT_GT(moved, 0.03);
  o.motion_prior_mean = start.body_pose;
  o.motion_prior_stddev = 1e-3;
  auto held = FitBody(*evaluator_, anatomy_, o, &start, Eigen::Vector3d::Zero());
  ASSERT_TRUE(held.ok()) << held.status();
  EXPECT_LT((held->params.body_pose - start.body_pose).cwiseAbs().maxCoeff(), 0.25 * moved);
  EXPECT_GT(held->objective, with_prior->objective);
  o.motion_prior_mean = Eigen::VectorXd::Zero(1);
  auto wrong = FitBody(*evaluator_, anatomy_, o, &start, Eigen::Vector3d::Zero());
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("motion_prior_mean"), std::string::npos);
  o.motion_prior_mean.resize(0);

  o.refine_give_up_above = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(FitBody(*evaluator_, anatomy_, o, &start, Eigen::Vector3d::Zero()).ok());
}

// Known measurements as a subspace of the betas (here β0 + β1 = 0.5): every answer of the fit and
// of the shared shape lies in it; a subspace of the wrong size is named.
TEST_F(BodyFitterTest, AShapeConstraintHoldsTheBetasInItsSubspace) {
  const Eigen::RowVector3d a(1, 1, 0);
  ShapeConstraint c;
  c.projector = Eigen::Matrix3d::Identity() - a.transpose() * a / 2;
  c.offset = a.transpose() * 0.25;
  const ParameterLayout layout{model_->skeleton.NumPoseDofs(), 3, c};
  BodyParams p = truth_;
  p.betas = Eigen::Vector3d(2, 0, -1);
  EXPECT_NEAR(layout.FromVector(layout.ToVector(p)).betas.head(2).sum(), 0.5, 1e-12);
  EXPECT_EQ(layout.FromVector(layout.ToVector(p)).betas[2], -1);

  BodyParams start = truth_;
  start.transl.x() += 0.02;
  BodyFitOptions o;
  o.refine_only = true;
  o.betas = 3;
  o.search.threads = 2;
  o.shape_constraint = c;
  auto fit = FitBody(*evaluator_, anatomy_, o, &start, Eigen::Vector3d::Zero());
  ASSERT_TRUE(fit.ok()) << fit.status();
  EXPECT_NEAR(fit->params.betas.head(2).sum(), 0.5, 1e-9) << fit->params.betas;
  std::vector<BodyParams> bodies = {truth_};
  auto shared = FitSharedShape({evaluator_.get()}, o, 1, &bodies);
  ASSERT_TRUE(shared.ok()) << shared.status();
  EXPECT_NEAR(shared->betas.head(2).sum(), 0.5, 1e-9) << shared->betas;
  EXPECT_EQ(bodies[0].betas, shared->betas);

  o.betas = 2;
  auto wrong = FitBody(*evaluator_, anatomy_, o, &start, Eigen::Vector3d::Zero());
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("shape_constraint is over 3 betas, the fit searches 2"),
            std::string::npos)
      << wrong.status();
}

TEST_F(BodyFitterTest, StopsWhenCancelled) {
  std::atomic<bool> cancel{true};
  BodyFitOptions o;
  o.search.particles = 40;
  FitControl control;
  control.cancel = &cancel;
  auto fit = FitBody(*evaluator_, anatomy_, o, &truth_, Eigen::Vector3d(0, 0, 0.5), control);
  ASSERT_TRUE(fit.ok());
  EXPECT_TRUE(fit->stopped);
  EXPECT_EQ(fit->evaluations, 0);
}

TEST_F(BodyFitterTest, ASharedShapeFitsSeveralFramesAtOnce) {
  // A second frame: the tube bent the other way, seen by its own evaluator.
  BodyParams second = truth_;
  second.body_pose[0] = -0.3;
  BodyMesh body;
  ASSERT_TRUE(Synthesizer::Create(model_).value()->Synthesize(second, &body).ok());
  std::vector<cv::Mat> masks;
  ASSERT_TRUE(
      renderer_->Render(body.vertices, model_->template_mesh.faces, rig_.cameras, &masks).ok());
  auto other = HypothesisEvaluator::Create(model_, rig_, renderer_).value();
  ASSERT_TRUE(other->SetObservations(masks).ok());
  // Each frame starts with a shape of its own, both off the truth, and a pose a little off.
  std::vector<BodyParams> bodies = {truth_, second};
  bodies[0].betas = Eigen::Vector3d(0.2, 0.0, 0.0);
  bodies[0].body_pose[0] += 0.05;
  bodies[1].betas = Eigen::Vector3d(0.4, -0.1, 0.0);
  bodies[1].transl.x() -= 0.01;
  const std::vector<const HypothesisEvaluator*> evaluators = {evaluator_.get(), other.get()};
  BodyFitOptions o;
  o.betas = 3;
  o.search.threads = 2;
  o.prior_weight = 1e-5;  // the test is of the images' evidence
  auto shared = FitSharedShape(evaluators, o, 2, &bodies);
  ASSERT_TRUE(shared.ok()) << shared.status();
  EXPECT_FALSE(shared->stopped);
  EXPECT_GE(shared->rounds, 1);
  EXPECT_LT(shared->objective, 0.5 * shared->start_objective);
  EXPECT_GT(shared->evaluations, 0);
  // Both bodies carry the one shape, which is near the truth's; each pose moved back to its own.
  EXPECT_EQ(bodies[0].betas, shared->betas);
  EXPECT_EQ(bodies[1].betas, shared->betas);
  EXPECT_LT((shared->betas.head(2) - truth_.betas.head(2)).norm(), 0.25) << shared->betas;
  EXPECT_NEAR(bodies[0].body_pose[0], truth_.body_pose[0], 0.03);
  EXPECT_NEAR(bodies[1].transl.x(), second.transl.x(), 0.005);
  ASSERT_EQ(shared->costs.size(), 2u);
  ASSERT_EQ(shared->per_view.size(), 2u);
  for (int f = 0; f < 2; ++f) {
    EXPECT_NEAR(shared->costs[f], evaluators[f]->Evaluate(bodies[f], {0, false}).value(), 1e-12);
    ASSERT_EQ(shared->per_view[f].size(), 4u);
    for (const SilhouetteScore& s : shared->per_view[f]) EXPECT_GT(s.recall, 0.9);
  }

  // Bad input is named.
  std::vector<BodyParams> one = {truth_};
  EXPECT_FALSE(FitSharedShape(evaluators, o, 2, &one).ok());  // two evaluators, one body
  EXPECT_FALSE(FitSharedShape({evaluator_.get(), nullptr}, o, 2, &bodies).ok());
  EXPECT_FALSE(FitSharedShape(evaluators, o, 0, &bodies).ok());
  std::vector<BodyParams> few = bodies;
  few[1].betas = Eigen::VectorXd::Zero(1);
  auto short_betas = FitSharedShape(evaluators, o, 2, &few);
  ASSERT_FALSE(short_betas.ok());
  EXPECT_NE(short_betas.status().message().find("body 1"), std::string::npos)
      << short_betas.status();
}

}  // namespace
}  // namespace scape
