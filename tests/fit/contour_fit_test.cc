#include "core/fit/contour_fit.h"

#include <limits>

#include <gtest/gtest.h>

#include "core/fit/body_fitter.h"
#include "tests/testing/tube_scene.h"

namespace scape {
namespace {

class ContourFitTest : public ::testing::Test {
 protected:
  void SetUp() override {
    testing::MakeTubeScene(50, 32, 3, 3, 800, testing::BentTubeTruth, &scene_);
    ASSERT_TRUE(scene_.evaluator->SetObservations(scene_.masks).ok());
    layout_ = ParameterLayout{scene_.model->skeleton.NumPoseDofs(), 3, {}};
    layout_.Bounds(scene_.model->skeleton, &lower_, &upper_);
    for (int i = 0; i < layout_.Size(); ++i) all_.push_back(i);
    prior_.hessian = Eigen::VectorXd::Zero(layout_.Size());
    prior_.centre = Eigen::VectorXd::Zero(layout_.Size());
  }

  absl::StatusOr<ContourFitResult> Fit(const Eigen::VectorXd& start,
                                       const ContourFitOptions& options = {}) {
    return FitContours(*scene_.evaluator, layout_, start, all_, lower_, upper_, prior_, 0.0,
                       options, [] { return false; }, &team_);
  }

  testing::TubeScene scene_;
  ParameterLayout layout_;
  Eigen::VectorXd lower_, upper_;
  std::vector<int> all_;
  DiagonalPrior prior_;
  ForkJoinTeam team_{2};
};

TEST_F(ContourFitTest, PullsAPerturbedBodyBackOntoTheSilhouettes) {
  const Eigen::VectorXd truth = layout_.ToVector(scene_.truth);
  Eigen::VectorXd start = truth;
  start.segment<3>(0) += Eigen::Vector3d(0.03, -0.02, 0.015);  // metres
  start[5] += 0.08;                                           // heading, radians
  start[6] -= 0.12;                                           // the first joint angle
  start[6 + 4] += 0.1;
  start.tail(3) += Eigen::Vector3d(-0.4, 0.3, 0.0);  // units of σ
  auto fit = Fit(start);
  ASSERT_TRUE(fit.ok()) << fit.status();
  EXPECT_FALSE(fit->stopped);
  EXPECT_GT(fit->accepted, 0);
  EXPECT_LT(fit->energy, 0.2 * fit->start_energy);
  // The image cost follows the outline energy down, to near the truth's own.
  const double start_cost = scene_.evaluator->Evaluate(layout_.FromVector(start), {0, false}).value();
  const double cost = scene_.evaluator->Evaluate(layout_.FromVector(fit->x), {0, false}).value();
  const double truth_cost = scene_.evaluator->Evaluate(scene_.truth, {0, false}).value();
  EXPECT_LT(cost, 0.3 * start_cost);
  EXPECT_LT(cost, truth_cost + 0.2 * (start_cost - truth_cost));
  // The root moves back to within a centimetre; the answer stays inside the bounds.
  EXPECT_LT((fit->x.segment<3>(0) - truth.segment<3>(0)).norm(), 0.01);
  EXPECT_LT((fit->x.segment<3>(0) - truth.segment<3>(0)).norm(),
            0.3 * (start.segment<3>(0) - truth.segment<3>(0)).norm());
  EXPECT_TRUE((fit->x.array() >= lower_.array()).all());
  EXPECT_TRUE((fit->x.array() <= upper_.array()).all());
}

TEST_F(ContourFitTest, StaysAtTheTruthAndHoldsWhatIsNotFree) {
  const Eigen::VectorXd truth = layout_.ToVector(scene_.truth);
  auto at_truth = Fit(truth);
  ASSERT_TRUE(at_truth.ok()) << at_truth.status();
  EXPECT_LE(at_truth->energy, at_truth->start_energy);
  EXPECT_LT((at_truth->x.segment<3>(0) - truth.segment<3>(0)).norm(), 0.005);
  // Only the translation free: every other entry comes back as it went in.
  Eigen::VectorXd start = truth;
  start[0] += 0.02;
  start[6] += 0.1;
  auto fit = FitContours(*scene_.evaluator, layout_, start, {0, 1, 2}, lower_, upper_, prior_, 0.0,
                         {}, [] { return false; }, &team_);
  ASSERT_TRUE(fit.ok()) << fit.status();
  EXPECT_EQ(fit->x.tail(layout_.Size() - 3), start.tail(layout_.Size() - 3));
  EXPECT_LT(fit->energy, fit->start_energy);
}

TEST_F(ContourFitTest, APriorPullsTowardsItsCentre) {
  Eigen::VectorXd start = layout_.ToVector(scene_.truth);
  prior_.hessian[0] = 1.0;
  prior_.centre[0] = start[0] + 0.05;
  // A prior far heavier than the image terms moves the root onto its centre.
  auto fit = FitContours(*scene_.evaluator, layout_, start, {0}, lower_, upper_, prior_, 1e3, {},
                         [] { return false; }, &team_);
  ASSERT_TRUE(fit.ok()) << fit.status();
  EXPECT_NEAR(fit->x[0], prior_.centre[0], 0.005);
}

TEST_F(ContourFitTest, StopsWhenOutOfTimeAndRejectsBadArguments) {
  const Eigen::VectorXd truth = layout_.ToVector(scene_.truth);
  Eigen::VectorXd start = truth;
  start[0] += 0.03;
  auto stopped = FitContours(*scene_.evaluator, layout_, start, all_, lower_, upper_, prior_, 0.0,
                             {}, [] { return true; }, &team_);
  ASSERT_TRUE(stopped.ok());
  EXPECT_TRUE(stopped->stopped);
  EXPECT_EQ(stopped->iterations, 0);
  EXPECT_EQ(stopped->x, start);

  ContourFitOptions bad;
  bad.huber_px = 0;
  EXPECT_EQ(Fit(start, bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad = {};
  bad.max_distance_px = bad.huber_px;
  EXPECT_EQ(Fit(start, bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad = {};
  bad.round_iterations = 0;
  EXPECT_EQ(Fit(start, bad).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Fit(start.head(4)).status().code(), absl::StatusCode::kInvalidArgument);
  auto out_of_range = FitContours(*scene_.evaluator, layout_, start, {layout_.Size()}, lower_,
                                  upper_, prior_, 0.0, {}, [] { return false; }, &team_);
  EXPECT_EQ(out_of_range.status().code(), absl::StatusCode::kInvalidArgument);
  auto fresh = HypothesisEvaluator::Create(scene_.model, scene_.rig, scene_.renderer).value();
  auto unobserved = FitContours(*fresh, layout_, start, all_, lower_, upper_, prior_, 0.0, {},
                                [] { return false; }, &team_);
  EXPECT_EQ(unobserved.status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST_F(ContourFitTest, FitBodyKeepsTheOutlineFitOnlyWhenItLowersTheObjective) {
  BodyParams start = scene_.truth;
  start.transl += Eigen::Vector3d(0.025, 0.02, -0.01);
  start.body_pose[0] -= 0.1;
  BodyFitOptions o;
  o.betas = 3;
  o.search.threads = 2;
  o.refine_only = true;
  o.refine_sweeps = 0;
  o.contour.iterations = 16;
  SkeletonAnatomy none;
  auto fit = FitBody(*scene_.evaluator, none, o, &start, Eigen::Vector3d::Zero());
  ASSERT_TRUE(fit.ok()) << fit.status();
  EXPECT_GT(fit->contour_evaluations, 0);
  EXPECT_EQ(fit->evaluations, fit->contour_evaluations);
  EXPECT_LT(fit->objective, fit->search_cost);
  EXPECT_TRUE(std::isfinite(fit->outline_energy));
  EXPECT_LT((fit->params.transl - scene_.truth.transl).norm(), 0.01);
  // Without it the same call returns its start.
  o.contour.iterations = 0;
  auto held = FitBody(*scene_.evaluator, none, o, &start, Eigen::Vector3d::Zero());
  ASSERT_TRUE(held.ok());
  EXPECT_EQ(held->params.transl, start.transl);
  EXPECT_EQ(held->outline_energy, std::numeric_limits<double>::infinity());
}

}  // namespace
}  // namespace scape
