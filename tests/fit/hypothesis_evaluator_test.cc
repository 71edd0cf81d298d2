#include "core/fit/hypothesis_evaluator.h"

#include <cmath>
#include <cstdio>
#include <random>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/testing/tube_scene.h"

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

// The cost along a scan of transl.x over [0, 12 mm] in steps of 0.25 mm.
std::vector<double> Scan(const HypothesisEvaluator& e, const BodyParams& truth) {
  std::vector<double> c;
  for (int k = 0; k <= 48; ++k) {
    BodyParams p = truth;
    p.transl.x() += 0.00025 * k;
    c.push_back(e.Evaluate(p, {0, false}).value());
  }
  return c;
}

TEST_F(HypothesisEvaluatorTest, SupersamplingKeepsTheCostsScaleAndSmoothsIt) {
  ASSERT_TRUE(evaluator_->SetObservations(masks_).ok());
  HypothesisEvaluatorOptions eo;
  eo.supersample = 2;
  auto fine = HypothesisEvaluator::Create(model_, rig_, renderer_, eo).value();
  ASSERT_TRUE(fine->SetObservations(masks_).ok());
  EXPECT_EQ(fine->Cameras(0)[0].width, 320);  // level 0 at twice the camera's size
  EXPECT_EQ(fine->Cameras(1)[0].width, 80);   // the others as before
  std::vector<cv::Mat> rendered;
  ASSERT_TRUE(fine->RenderHypothesis(truth_, {0, false}, &rendered).ok());
  ASSERT_EQ(rendered.size(), 4u);
  EXPECT_EQ(rendered[0].size(), masks_[0].size());  // overlays get the camera's size
  // The same scale: in pixels of the camera, whatever the factor; the same precision and recall.
  for (double dx : {0.02, 0.05, 0.1}) {
    BodyParams p = truth_;
    p.transl.x() += dx;
    std::vector<SilhouetteScore> v1, v2;
    const double c1 = evaluator_->Evaluate(p, {0, false}, &v1).value();
    const double c2 = fine->Evaluate(p, {0, false}, &v2).value();
    EXPECT_GT(c2, 0.7 * c1) << dx;
    EXPECT_LT(c2, 1.4 * c1) << dx;
    ASSERT_EQ(v2.size(), 4u);
    for (int v = 0; v < 4; ++v) {
      EXPECT_NEAR(v2[v].precision, v1[v].precision, 0.03) << dx;
      EXPECT_NEAR(v2[v].recall, v1[v].recall, 0.03) << dx;
    }
  }
  // A body moving by fractions of a pixel: the cost at 1x stays flat over some steps, where no
  // pixel centre crosses the outline; supersampled it moves at every step.
  const std::vector<double> s1 = Scan(*evaluator_, truth_), s2 = Scan(*fine, truth_);
  const auto flat = [](const std::vector<double>& s) {
    int n = 0;
    for (size_t k = 1; k < s.size(); ++k) n += s[k] == s[k - 1];
    return n;
  };
  EXPECT_GT(flat(s1), 0);
  EXPECT_LT(flat(s2), flat(s1));
  eo.supersample = 3;
  auto bad = HypothesisEvaluator::Create(model_, rig_, renderer_, eo);
  EXPECT_THAT(std::string(bad.status().message()),
              HasSubstr("supersample must be 1, 2 or 4, got 3"));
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
