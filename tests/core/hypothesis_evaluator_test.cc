#include "core/fit/hypothesis_evaluator.h"

#include <random>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/core/tube_scene.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

class HypothesisEvaluatorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    testing::TubeScene scene;
    testing::MakeTubeScene(
        60, 40, 4, 4, 1200,
        [](const ScapeModel& m) {
          BodyParams p;
          p.body_pose = Eigen::VectorXd::Zero(m.skeleton.NumPoseDofs());
          p.body_pose[0] = 0.4;
          p.betas = Eigen::Vector2d(1.0, -0.5);
          return p;
        },
        &scene);
    model_ = scene.model;
    rig_ = scene.rig;
    renderer_ = scene.renderer;
    evaluator_ = std::move(scene.evaluator);
    truth_ = scene.truth;
    masks_ = scene.masks;
  }

  std::shared_ptr<const ScapeModel> model_;
  CameraRig rig_;
  std::shared_ptr<SilhouetteRenderer> renderer_;
  std::unique_ptr<HypothesisEvaluator> evaluator_;
  BodyParams truth_;
  std::vector<cv::Mat> masks_;
};

TEST_F(HypothesisEvaluatorTest, TheTrueBodyCostsLeastAndCostGrowsWithError) {
  ASSERT_TRUE(evaluator_->SetObservations(masks_).ok());
  std::vector<SilhouetteScore> per_view;
  EvaluationTiming timing;
  const double best = evaluator_->Evaluate(truth_, {0, false}, &per_view, &timing).value();
  EXPECT_LT(best, 0.01);  // float synthesis against double: at most a few boundary pixels
  ASSERT_EQ(per_view.size(), 4u);
  for (const auto& s : per_view) {
    EXPECT_GT(s.precision, 0.99);
    EXPECT_GT(s.recall, 0.99);
  }
  EXPECT_EQ(timing.evaluations, 1);
  EXPECT_GT(timing.synthesis, 0);
  EXPECT_GT(timing.render, 0);
  double last = best;
  for (double dx : {0.02, 0.05, 0.1}) {
    BodyParams p = truth_;
    p.transl.x() += dx;
    const double c = evaluator_->Evaluate(p, {0, false}).value();
    EXPECT_GT(c, last) << dx;
    last = c;
  }
  BodyParams bent = truth_;
  bent.body_pose[0] = -0.2;
  EXPECT_GT(evaluator_->Evaluate(bent, {0, false}).value(), best + 0.05);
  // The low-detail mesh and lower resolutions agree on which hypothesis is better.
  for (int level = 0; level < 3; ++level) {
    const EvaluationLevel l{level, true};
    EXPECT_LT(evaluator_->Evaluate(truth_, l).value(), evaluator_->Evaluate(bent, l).value());
  }
  EXPECT_EQ(evaluator_->Cameras(2)[0].width, 40);
}

TEST_F(HypothesisEvaluatorTest, DroppedViewsAreLeftOutAndBadMasksRejected) {
  std::vector<cv::Mat> masks = masks_;
  masks[2] = cv::Mat();
  ASSERT_TRUE(evaluator_->SetObservations(masks).ok());
  std::vector<SilhouetteScore> per_view;
  ASSERT_TRUE(evaluator_->Evaluate(truth_, {0, false}, &per_view).ok());
  EXPECT_EQ(per_view.size(), 3u);
  masks[1] = cv::Mat::zeros(10, 10, CV_8UC1);
  auto bad = evaluator_->SetObservations(masks);
  EXPECT_THAT(std::string(bad.message()), HasSubstr("camera 'cam01': expected a 160x120"));
  EXPECT_FALSE(evaluator_->SetObservations({masks_[0]}).ok());
  EXPECT_FALSE(evaluator_->SetObservations(std::vector<cv::Mat>(4)).ok());
}

TEST_F(HypothesisEvaluatorTest, ConcurrentEvaluationsAgree) {
  ASSERT_TRUE(evaluator_->SetObservations(masks_).ok());
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n;
  std::vector<BodyParams> hyps(16, truth_);
  for (auto& h : hyps) h.transl = Eigen::Vector3d(0.05 * n(rng), 0.05 * n(rng), 0);
  std::vector<double> serial(hyps.size()), parallel(hyps.size());
  for (size_t i = 0; i < hyps.size(); ++i)
    serial[i] = evaluator_->Evaluate(hyps[i], {1, false}).value();
  std::vector<std::thread> pool;
  for (int t = 0; t < 2; ++t)
    pool.emplace_back([&, t] {
      for (size_t i = t; i < hyps.size(); i += 2)
        parallel[i] = evaluator_->Evaluate(hyps[i], {1, false}).value();
    });
  for (auto& th : pool) th.join();
  EXPECT_EQ(serial, parallel);
}

TEST_F(HypothesisEvaluatorTest, NeedsObservationsAndValidLevels) {
  auto none = evaluator_->Evaluate(truth_, {0, false});
  EXPECT_EQ(none.status().code(), absl::StatusCode::kFailedPrecondition);
  ASSERT_TRUE(evaluator_->SetObservations(masks_).ok());
  EXPECT_FALSE(evaluator_->Evaluate(truth_, {5, false}).ok());
  HypothesisEvaluatorOptions eo;
  eo.cost.a = 1.5;
  EXPECT_FALSE(HypothesisEvaluator::Create(model_, rig_, renderer_, eo).ok());
}

}  // namespace
}  // namespace scape
