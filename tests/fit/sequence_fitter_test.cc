#include "core/fit/sequence_fitter.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>

#include <numbers>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/body/human_skeleton.h"
#include "core/body/rotation.h"
#include "core/capture/accuracy.h"
#include "tests/testing/tube_scene.h"

namespace scape {
namespace {

// A short "sequence" of the tube bending a little more in each frame.
class SequenceFitterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    testing::MakeTubeScene(
        40, 24, 3, 3, 600,
        [](const ScapeModel& m) {
          BodyParams p;
          p.transl = Eigen::Vector3d(0.05, -0.04, 0.02);
          p.body_pose = Eigen::VectorXd::Zero(m.skeleton.NumPoseDofs());
          p.body_pose[0] = 0.3;
          p.betas = Eigen::Vector3d(0.7, -0.4, 0.0);
          return p;
        },
        &scene_);
    options_.cold.search.particles = 60;
    options_.cold.search.layers = 8;
    options_.cold.betas = 3;
    options_.cold.headings = 2;
    options_.track = options_.cold;
    options_.track.search.layers = 4;
    options_.shape_frames = 2;
    options_.evaluator.low_detail_faces = 600;
    options_.cold_restarts = 1;  // one whole fit per cold frame, but in the test of restarts
  }

  std::vector<cv::Mat> MasksOf(const BodyParams& p) {
    BodyMesh body;
    EXPECT_TRUE(Synthesizer::Create(scene_.model).value()->Synthesize(p, &body).ok());
    std::vector<cv::Mat> masks;
    EXPECT_TRUE(
        scene_.renderer
            ->Render(body.vertices, scene_.model->template_mesh.faces, scene_.rig.cameras, &masks)
            .ok());
    return masks;
  }

  testing::TubeScene scene_;
  SequenceFitOptions options_;
};

TEST_F(SequenceFitterTest, TracksFramesWithOneSharedShape) {
  auto fitter = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, options_).value();
  std::vector<FrameFitResult> fits;
  std::vector<FitProgress> progress;
  for (int f = 0; f < 4; ++f) {
    BodyParams p = scene_.truth;
    p.body_pose[0] += 0.1 * f;
    FitControl control;
    control.progress = [&](const FitProgress& pr) { progress.push_back(pr); };
    auto fit = fitter->FitFrame(10 + f, 0.04 * f, MasksOf(p), control);
    ASSERT_TRUE(fit.ok()) << fit.status();
    EXPECT_EQ(fit->frame, 10 + f);
    EXPECT_EQ(fit->tracked, f > 0);
    EXPECT_FALSE(fit->stopped);
    EXPECT_GT(fit->precision, 0.85) << "frame " << f;
    EXPECT_GT(fit->recall, 0.85) << "frame " << f;
    ASSERT_EQ(fit->views.size(), 4u);
    EXPECT_EQ(fit->views[0], "cam00");
    EXPECT_EQ(fit->joints.size(), static_cast<size_t>(scene_.model->skeleton.NumJoints()));
    fits.push_back(*fit);
  }
  // Progress was reported for every frame, layer by layer, and ends with the fit on the outlines
  // (a tracked frame's only stage by default).
  ASSERT_FALSE(progress.empty());
  EXPECT_EQ(progress.front().frame, 10);
  EXPECT_EQ(progress.back().frame, 13);
  EXPECT_EQ(progress.back().stage, "outline");
  // After the shape frames the shape is held: frames 2 and 3 share their betas exactly.
  EXPECT_EQ(fits[2].params.betas, fits[3].params.betas);
  EXPECT_EQ(fits[3].params.betas, fitter->shape());
  EXPECT_EQ(fitter->frames_fitted(), 4);
  // Tracking follows the bend: frame 3's body matches frame 3's silhouettes better than frame 0's
  // (the tube's symmetry makes the angles themselves ambiguous).
  const auto overlap = [&](const BodyParams& fitted, int frame) {
    BodyParams p = scene_.truth;
    p.body_pose[0] += 0.1 * frame;
    const std::vector<cv::Mat> truth = MasksOf(p);
    const std::vector<cv::Mat> body = fitter->RenderSilhouettes(fitted).value();
    double sum = 0;
    for (size_t c = 0; c < truth.size(); ++c)
      sum += cv::countNonZero(truth[c] & body[c]) /
             static_cast<double>(cv::countNonZero(truth[c] | body[c]));
    return sum / truth.size();
  };
  EXPECT_GT(overlap(fits[3].params, 3), overlap(fits[3].params, 0) + 0.02);
  // Reset forgets the sequence: the next frame is cold again.
  fitter->Reset();
  auto again = fitter->FitFrame(20, 0, MasksOf(scene_.truth));
  ASSERT_TRUE(again.ok());
  EXPECT_FALSE(again->tracked);
}

TEST_F(SequenceFitterTest, AStartBodyIsTrackedFromAndBadInputIsRejected) {
  auto fitter = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, options_).value();
  EXPECT_FALSE(fitter->FitFrame(0, 0, {cv::Mat()}).ok());  // 1 mask for 4 cameras
  const std::vector<cv::Mat> none(4);
  EXPECT_FALSE(fitter->FitFrame(0, 0, none).ok());  // no foreground anywhere
  BodyParams bad = scene_.truth;
  bad.body_pose.resize(1);
  EXPECT_FALSE(fitter->SetStart(bad).ok());
  ASSERT_TRUE(fitter->SetStart(scene_.truth).ok());
  EXPECT_EQ(fitter->shape(), scene_.truth.betas);
  auto fit = fitter->FitFrame(0, 0, scene_.masks);
  ASSERT_TRUE(fit.ok()) << fit.status();
  EXPECT_TRUE(fit->tracked);
  EXPECT_GT(fit->recall, 0.9);
  // A dropped view is left out of the views.
  std::vector<cv::Mat> three = scene_.masks;
  three[2] = cv::Mat();
  auto dropped = fitter->FitFrame(1, 0, three);
  ASSERT_TRUE(dropped.ok());
  EXPECT_EQ(dropped->views, (std::vector<std::string>{"cam00", "cam01", "cam03"}));
  for (const bool cold : {true, false}) {
    SequenceFitOptions turned = options_;
    (cold ? turned.cold_heading_turns : turned.track_heading_turns) = {0.25, std::nan("")};
    auto refused = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, turned);
    ASSERT_FALSE(refused.ok());
    EXPECT_NE(refused.status().message().find(cold ? "cold_heading_turns" : "track_heading_turns"),
              std::string::npos)
        << refused.status();
    SequenceFitOptions once = options_;
    (cold ? once.cold_jump_rounds : once.track_jump_rounds) = 0;
    auto no_rounds = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, once);
    ASSERT_FALSE(no_rounds.ok());
    EXPECT_NE(no_rounds.status().message().find("jump_rounds"), std::string::npos)
        << no_rounds.status();
  }
  for (const double ratio : {0.9, std::nan("")}) {
    SequenceFitOptions eager = options_;
    eager.jump_give_up_ratio = ratio;
    auto bad = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, eager);
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(bad.status().message().find("jump_give_up_ratio"), std::string::npos)
        << bad.status();
  }
}

TEST_F(SequenceFitterTest, CancellationStopsTheFitAndKeepsTheBestSoFar) {
  auto fitter = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, options_).value();
  std::atomic<bool> cancel{false};
  FitControl control;
  control.cancel = &cancel;
  control.progress = [&](const FitProgress& p) {
    if (p.layer >= 2) cancel = true;
  };
  auto fit = fitter->FitFrame(0, 0, scene_.masks, control);
  ASSERT_TRUE(fit.ok()) << fit.status();
  EXPECT_TRUE(fit->stopped);
  EXPECT_LT(fit->evaluations, 8 * 60);
}

TEST_F(SequenceFitterTest, ATimeBudgetIsTheWholeFramesNotEachSearchs) {
  // Each progress report (a layer or a refinement) takes 10 ms more, so the cold search (about 16
  // reports, 0.35 s here) ends inside the frame's 0.5 s and its polish and heading turns (about
  // 70 more reports) cannot: they get what is left of the frame's budget, not a budget each, and
  // the frame stops (with a budget per call it ran 1.9 s). On a machine slow enough to stop the
  // cold search itself, the frame stops there.
  auto fitter = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, options_).value();
  FitControl control;
  control.time_budget_s = 0.5;
  int reports = 0;
  control.progress = [&](const FitProgress&) {
    ++reports;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  };
  auto fit = fitter->FitFrame(0, 0, scene_.masks, control);
  ASSERT_TRUE(fit.ok()) << fit.status();
  EXPECT_TRUE(fit->stopped);
  EXPECT_LT(reports, 0.5 / 0.01 + 2);
  EXPECT_EQ(fit->per_view.size(), 4u);
  // Without a budget the same frame runs to its end.
  auto free_fitter =
      SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, options_).value();
  auto full = free_fitter->FitFrame(0, 0, scene_.masks);
  ASSERT_TRUE(full.ok());
  EXPECT_FALSE(full->stopped);
  EXPECT_GT(full->evaluations, fit->evaluations);
}

TEST_F(SequenceFitterTest, ABatchShapeIsFittedToTheShapeFramesAndCarriedByTheLast) {
  SequenceFitOptions o = options_;
  o.shape_rounds = 2;
  o.motion_prior_stddev = 0.1;
  auto fitter = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, o).value();
  std::vector<FrameFitResult> fits;
  for (int f = 0; f < 3; ++f) {
    BodyParams p = scene_.truth;
    p.body_pose[0] += 0.15 * f;
    auto fit = fitter->FitFrame(f, 0.04 * f, MasksOf(p));
    ASSERT_TRUE(fit.ok()) << fit.status();
    EXPECT_GT(fit->recall, 0.85) << "frame " << f;
    fits.push_back(*fit);
  }
  // The second frame (options_.shape_frames = 2) fits the shape to both and carries it; the third
  // holds it.
  EXPECT_EQ(fits[1].params.betas, fitter->shape());
  EXPECT_EQ(fits[2].params.betas, fitter->shape());
  EXPECT_NE(fits[0].params.betas, fitter->shape());
  // Its first two betas (the tube's radius and length) are near the truth's.
  EXPECT_LT((fitter->shape().head(2) - scene_.truth.betas.head(2)).norm(), 0.35)
      << fitter->shape().transpose();

  SequenceFitOptions bad = options_;
  bad.shape_rounds = 9;
  EXPECT_FALSE(SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, bad).ok());
  bad = options_;
  bad.motion_prior_stddev = -1;
  EXPECT_FALSE(SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, bad).ok());
}

TEST_F(SequenceFitterTest, IsDeterministicForASeedWhateverTheThreads) {
  std::vector<BodyParams> results;
  for (int threads : {1, 2}) {
    SequenceFitOptions o = options_;
    o.shape_rounds = 2;  // the batch shape too
    o.cold.search.threads = o.track.search.threads = threads;
    auto fitter = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, o).value();
    ASSERT_TRUE(fitter->FitFrame(0, 0, scene_.masks).ok());
    // The second frame fits the shared shape to both (options_.shape_frames = 2).
    BodyParams bent = scene_.truth;
    bent.body_pose[0] += 0.1;
    auto fit = fitter->FitFrame(1, 0.04, MasksOf(bent));
    ASSERT_TRUE(fit.ok()) << fit.status();
    results.push_back(fit->params);
  }
  EXPECT_EQ(results[0].body_pose, results[1].body_pose);
  EXPECT_EQ(results[0].betas, results[1].betas);
  EXPECT_EQ(results[0].transl, results[1].transl);
  EXPECT_EQ(results[0].global_orient, results[1].global_orient);
}

TEST_F(SequenceFitterTest, ColdRestartsKeepTheLowestCostOfWholeFitsWithTheirOwnSeeds) {
  // Restart k is the whole cold fit with every search's seed moved by k * 1000003: fitted alone
  // with those seeds, each restart gives its own answer, and two restarts keep the cheaper one
  // and count both's evaluations.
  std::vector<FrameFitResult> alone;
  for (const uint64_t seed : {uint64_t{1}, uint64_t{1} + 1000003}) {
    SequenceFitOptions o = options_;
    o.cold.search.seed = o.track.search.seed = seed;
    auto fitter = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, o).value();
    auto fit = fitter->FitFrame(0, 0, scene_.masks);
    ASSERT_TRUE(fit.ok()) << fit.status();
    alone.push_back(*fit);
  }
  ASSERT_NE(alone[0].cost, alone[1].cost) << "the seeds should land apart";
  const FrameFitResult& cheaper = alone[0].cost < alone[1].cost ? alone[0] : alone[1];
  SequenceFitOptions o = options_;
  o.cold_restarts = 2;
  auto fitter = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, o).value();
  auto fit = fitter->FitFrame(0, 0, scene_.masks);
  ASSERT_TRUE(fit.ok()) << fit.status();
  EXPECT_FALSE(fit->tracked);
  EXPECT_EQ(fit->cost, cheaper.cost);
  EXPECT_EQ(fit->params.body_pose, cheaper.params.body_pose);
  EXPECT_EQ(fit->params.betas, cheaper.params.betas);
  EXPECT_EQ(fit->evaluations, alone[0].evaluations + alone[1].evaluations);
  // A tracked frame is not restarted.
  BodyParams bent = scene_.truth;
  bent.body_pose[0] += 0.1;
  auto next = fitter->FitFrame(1, 0.04, MasksOf(bent));
  ASSERT_TRUE(next.ok()) << next.status();
  EXPECT_TRUE(next->tracked);
  EXPECT_LT(next->evaluations, fit->evaluations / 2);

  for (const int bad : {0, 17}) {
    o.cold_restarts = bad;
    auto created = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, o);
    ASSERT_FALSE(created.ok());
    EXPECT_NE(created.status().message().find("cold_restarts must be in [1, 16]"),
              std::string::npos)
        << created.status();
  }
}

TEST_F(SequenceFitterTest, ATrackedFrameAfterATrackedOneStartsFromTheMotionsPrediction) {
  // The tube slides 4 cm along x each frame. After two tracked frames the next start is the last
  // body moved on by the fraction of its last change; moved on all the way, its surface is nearer
  // the next frame's truth than the last body's is. Without prediction it is the last body.
  const auto truth = [&](int f) {
    BodyParams p = scene_.truth;
    p.transl.x() += 0.04 * f;
    return p;
  };
  for (const double fraction : {0.0, 1.0}) {
    SequenceFitOptions o = options_;
    o.motion_prediction = fraction;
    auto fitter = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, o).value();
    // Where a body's surface is: the mean of its vertices.
    const auto centre = [&](const BodyParams& p) -> Eigen::Vector3d {
      return fitter->SynthesizeMesh(p).value().vertices.colwise().mean().transpose();
    };
    EXPECT_FALSE(fitter->NextStart().has_value());  // cold
    std::vector<FrameFitResult> fits;
    for (int f = 0; f < 3; ++f) {
      auto fit = fitter->FitFrame(f, 0.04 * f, MasksOf(truth(f)));
      ASSERT_TRUE(fit.ok()) << fit.status();
      fits.push_back(*fit);
      ASSERT_TRUE(fitter->NextStart().has_value());
      // After the cold frame the start is that frame's body whatever the fraction.
      if (f == 0) {
        EXPECT_EQ(fitter->NextStart()->transl, fit->params.transl);
      }
    }
    const BodyParams next = *fitter->NextStart();
    const BodyParams expected =
        PredictMotion(scene_.model->skeleton, fits[1].params, fits[2].params, fraction);
    EXPECT_EQ(next.transl, expected.transl);
    EXPECT_EQ(next.global_orient, expected.global_orient);
    EXPECT_EQ(next.body_pose, expected.body_pose);
    EXPECT_EQ(next.betas, fits[2].params.betas);
    const Eigen::Vector3d goal = centre(truth(3));
    if (fraction == 0) {
      EXPECT_EQ(next.transl, fits[2].params.transl);
    } else {
      EXPECT_LT((centre(next) - goal).norm(), 0.5 * (centre(fits[2].params) - goal).norm())
          << "predicted " << centre(next).transpose() << ", last "
          << centre(fits[2].params).transpose() << ", truth " << goal.transpose();
    }
    // The frame is tracked from there and found.
    auto fit = fitter->FitFrame(3, 0.12, MasksOf(truth(3)));
    ASSERT_TRUE(fit.ok()) << fit.status();
    EXPECT_TRUE(fit->tracked);
    EXPECT_LT((centre(fit->params) - goal).norm(), 0.01);
    // SetStart and Reset forget the motion.
    ASSERT_TRUE(fitter->SetStart(fit->params).ok());
    EXPECT_EQ(fitter->NextStart()->transl, fit->params.transl);
    fitter->Reset();
    EXPECT_FALSE(fitter->NextStart().has_value());
    // A sequence carried on by another fitter from its last two bodies and its frame count starts
    // and fits its next frame as the unbroken track did, holding the shape.
    auto carried = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, o).value();
    SequenceProgress progress;
    progress.before = fits[1].params;
    progress.shape = fits[2].shape;
    progress.frames_fitted = -1;
    EXPECT_FALSE(carried->SetStart(fits[2].params, &progress).ok());
    progress.frames_fitted = 3;
    ASSERT_TRUE(carried->SetStart(fits[2].params, &progress).ok());
    EXPECT_EQ(carried->frames_fitted(), 3);
    EXPECT_EQ(carried->NextStart()->transl, expected.transl);
    EXPECT_EQ(carried->NextStart()->body_pose, expected.body_pose);
    auto again = carried->FitFrame(3, 0.12, MasksOf(truth(3)));
    ASSERT_TRUE(again.ok()) << again.status();
    EXPECT_TRUE(again->tracked);
    EXPECT_LT((again->params.transl - fit->params.transl).norm(), 1e-6);
    EXPECT_LT((again->params.body_pose - fit->params.body_pose).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_EQ(again->params.betas, fits[2].shape);
    EXPECT_EQ(again->params.betas, fit->params.betas);
  }
  for (const double bad : {-0.1, 1.5, std::nan("")}) {
    SequenceFitOptions o = options_;
    o.motion_prediction = bad;
    auto created = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, o);
    ASSERT_FALSE(created.ok());
    EXPECT_NE(created.status().message().find("motion_prediction must be in [0, 1]"),
              std::string::npos)
        << created.status();
  }
}

TEST_F(SequenceFitterTest, RendersAndSynthesizesBodies) {
  auto fitter = SequenceFitter::Create(scene_.model, scene_.rig, scene_.renderer, options_).value();
  auto masks = fitter->RenderSilhouettes(scene_.truth);
  ASSERT_TRUE(masks.ok());
  ASSERT_EQ(masks->size(), 4u);
  for (size_t c = 0; c < 4; ++c)
    EXPECT_EQ(cv::countNonZero((*masks)[c] != scene_.masks[c]), 0) << "camera " << c;
  auto mesh = fitter->SynthesizeMesh(scene_.truth);
  ASSERT_TRUE(mesh.ok());
  EXPECT_EQ(mesh->faces.rows(), scene_.model->template_mesh.faces.rows());
}

TEST(FitAccuracy, ComparesJointsVerticesAndHeight) {
  FrameFitResult fit;
  fit.frame = 3;
  fit.joints = {{"pelvis", Eigen::Vector3d(0, 0, 1)}, {"head", Eigen::Vector3d(0, 0, 1.6)}};
  fit.measurements = {{"height", 1.70}};
  fit.precision = 0.9;
  fit.recall = 0.8;
  FrameGroundTruth truth;
  truth.joints = {{"pelvis", Eigen::Vector3d(0, 0.01, 1)},
                  {"head", Eigen::Vector3d(0, 0, 1.63)},
                  {"tail", Eigen::Vector3d(5, 5, 5)}};
  truth.height_m = 1.72;
  TriMesh fitted;
  fitted.vertices = Vertices::Zero(2, 3);
  Vertices truth_vertices = Vertices::Zero(2, 3);
  truth_vertices(1, 0) = 0.004;
  const FrameAccuracy a = CompareFrame(fit, &fitted, truth, &truth_vertices);
  EXPECT_EQ(a.joints_compared, 2);
  ASSERT_TRUE(a.mpjpe_mm);
  EXPECT_NEAR(*a.mpjpe_mm, 20.0, 1e-9);
  ASSERT_TRUE(a.vertex_error_mm);
  EXPECT_NEAR(*a.vertex_error_mm, 2.0, 1e-9);
  ASSERT_TRUE(a.height_error_mm);
  EXPECT_NEAR(*a.height_error_mm, 20.0, 1e-9);
  // A body not in correspondence has no vertex error.
  Vertices other = Vertices::Zero(3, 3);
  EXPECT_FALSE(CompareFrame(fit, &fitted, truth, &other).vertex_error_mm);
  // Per joint: the shared ones in the truth's order.
  ASSERT_EQ(a.joint_error_mm.size(), 2u);
  EXPECT_EQ(a.joint_error_mm[0].first, "pelvis");
  EXPECT_NEAR(a.joint_error_mm[0].second, 10.0, 1e-9);
  EXPECT_EQ(a.joint_error_mm[1].first, "head");
  EXPECT_NEAR(a.joint_error_mm[1].second, 30.0, 1e-9);
  // Summed per joint over the frames that have it: a frame without the head leaves its mean alone.
  FrameAccuracy b = a;
  b.joint_error_mm = {{"pelvis", 30.0}};
  const SequenceAccuracy s = Summarize({a, a, b});
  EXPECT_EQ(s.frames, 3);
  EXPECT_NEAR(*s.mpjpe_mm, 20.0, 1e-9);
  EXPECT_NEAR(s.precision, 0.9, 1e-12);
  ASSERT_EQ(s.joint_error_mm.size(), 2u);
  EXPECT_EQ(s.joint_error_mm[0].first, "pelvis");
  EXPECT_NEAR(s.joint_error_mm[0].second, 50.0 / 3, 1e-9);
  EXPECT_EQ(s.joint_error_mm[1].first, "head");
  EXPECT_NEAR(s.joint_error_mm[1].second, 30.0, 1e-9);
  const nlohmann::json j = AccuracyToJson(s);
  EXPECT_NEAR(j.at("joint_error_mm").at("head").get<double>(), 30.0, 1e-9);
  EXPECT_EQ(j.at("joint_error_mm").size(), 2u);
  const nlohmann::json f = FrameAccuracyToJson(a);
  EXPECT_EQ(f.at("frame").get<int>(), 3);
  EXPECT_NEAR(f.at("vertex_error_mm").get<double>(), 2.0, 1e-9);
  EXPECT_NEAR(f.at("joint_error_mm").at("pelvis").get<double>(), 10.0, 1e-9);
  EXPECT_FALSE(FrameAccuracyToJson(FrameAccuracy{}).contains("joint_error_mm"));
  // No truth pose: no heading error, no flips key.
  EXPECT_FALSE(a.heading_error_deg);
  EXPECT_FALSE(j.contains("flips"));
}

TEST(Accuracy, HeadingErrorIsTheTurnAboutUpAndFlipsCountTheFramesPastNinetyDegrees) {
  FrameFitResult fit;
  fit.params.global_orient = Eigen::Vector3d(0, 0, 0.3);
  FrameGroundTruth truth;
  truth.params = BodyParams();
  truth.params->global_orient = Eigen::Vector3d(0, 0, -0.2);
  const FrameAccuracy near = CompareFrame(fit, nullptr, truth, nullptr);
  ASSERT_TRUE(near.heading_error_deg);
  EXPECT_NEAR(*near.heading_error_deg, 0.5 * 180 / std::numbers::pi, 1e-9);
  // A lean does not count as a turn; a body seen from its back does, whichever way round.
  FrameGroundTruth upright = truth;
  upright.params->global_orient.setZero();
  fit.params.global_orient = Eigen::Vector3d(0.3, 0, 0);  // leaning forward
  EXPECT_NEAR(*CompareFrame(fit, nullptr, upright, nullptr).heading_error_deg, 0.0, 1e-9);
  fit.params.global_orient = Eigen::Vector3d(0, 0, -0.2 + 2.9);
  const FrameAccuracy back = CompareFrame(fit, nullptr, truth, nullptr);
  EXPECT_NEAR(*back.heading_error_deg, 2.9 * 180 / std::numbers::pi, 1e-9);
  const SequenceAccuracy s = Summarize({near, back, near});
  EXPECT_EQ(s.flips, 1);
  EXPECT_NEAR(*s.heading_error_deg, (2 * 0.5 + 2.9) / 3 * 180 / std::numbers::pi, 1e-9);
  EXPECT_EQ(AccuracyToJson(s).at("flips").get<int>(), 1);
}

TEST(PredictMotion, MovesTheBodyOnByAFractionOfItsLastChangeInsideTheLimits) {
  const Skeleton skel = Skeleton::Create(HumanJoints()).value();
  BodyParams before, previous;
  before.transl = Eigen::Vector3d(0.1, 0.2, 0.9);
  previous.transl = Eigen::Vector3d(0.14, 0.17, 0.9);
  before.global_orient = Eigen::Vector3d(0, 0, 3.0);  // turning through ±π about z
  previous.global_orient = Eigen::Vector3d(0, 0, 3.1);
  before.body_pose = previous.body_pose = Eigen::VectorXd::Zero(skel.NumPoseDofs());
  before.body_pose[0] = 0.1;
  previous.body_pose[0] = 0.2;
  // The elbow's flexion runs towards its limit.
  const int elbow = skel.DofOffset(skel.FindJoint("l_forearm"));
  const JointDof& dof = skel.joint(skel.FindJoint("l_forearm")).dofs[0];
  before.body_pose[elbow] = dof.max_angle - 0.15;
  previous.body_pose[elbow] = dof.max_angle - 0.05;
  previous.betas = Eigen::Vector3d(0.5, -0.2, 0.1);
  before.betas = Eigen::Vector3d::Zero(3);

  const BodyParams same = PredictMotion(skel, before, previous, 0);
  EXPECT_EQ(same.transl, previous.transl);
  EXPECT_EQ(same.global_orient, previous.global_orient);
  EXPECT_EQ(same.body_pose, previous.body_pose);

  const BodyParams on = PredictMotion(skel, before, previous, 1);
  EXPECT_TRUE(on.transl.isApprox(Eigen::Vector3d(0.18, 0.14, 0.9), 1e-12));
  EXPECT_NEAR(on.body_pose[0], 0.3, 1e-12);
  EXPECT_EQ(on.body_pose[elbow], dof.max_angle);  // held at the limit, not 0.05 past it
  EXPECT_EQ(on.betas, previous.betas);
  // The root turned 0.1 rad about z, and turns 0.1 more: to 3.2 rad, i.e. −(2π − 3.2).
  const Eigen::Matrix3d expected = AxisAngleToMatrix(Eigen::Vector3d(0, 0, 3.2));
  EXPECT_TRUE(AxisAngleToMatrix(on.global_orient).isApprox(expected, 1e-9))
      << on.global_orient.transpose();
  const BodyParams half = PredictMotion(skel, before, previous, 0.5);
  EXPECT_TRUE(AxisAngleToMatrix(half.global_orient)
                  .isApprox(AxisAngleToMatrix(Eigen::Vector3d(0, 0, 3.15)), 1e-9));
  EXPECT_NEAR(half.body_pose[0], 0.25, 1e-12);
}

}  // namespace
}  // namespace scape
