#include "core/fit/capture.h"

#include <cmath>
#include <filesystem>
#include <numbers>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/body/human_skeleton.h"
#include "core/fit/camera_io.h"
#include "tests/core/test_util.h"

namespace scape {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

// A body-like silhouette: a tall ellipse (torso) with a wide bar (arms), 160 x 120.
cv::Mat Figure() {
  cv::Mat m = cv::Mat::zeros(120, 160, CV_8UC1);
  cv::ellipse(m, {80, 60}, {18, 45}, 0, 0, 360, cv::Scalar(255), cv::FILLED);
  cv::rectangle(m, cv::Rect(40, 35, 80, 10), cv::Scalar(255), cv::FILLED);
  return m;
}

int Area(const cv::Mat& m) { return cv::countNonZero(m); }

int Components(const cv::Mat& m) {
  cv::Mat labels;
  return cv::connectedComponents(m, labels, 8) - 1;
}

// Background regions enclosed by the foreground.
int Holes(const cv::Mat& m) {
  cv::Mat padded, labels;
  cv::copyMakeBorder(255 - m, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(255));
  return cv::connectedComponents(padded, labels, 4) - 2;  // minus the label 0 and the outside
}

CameraRig SmallRig() {
  return MakeRingRig(3, 3.0, 1.5, Eigen::Vector3d(0, 0, 0.9), 160, 120, 60.0);
}

TEST(SilhouetteNoise, ValidateNamesTheField) {
  SilhouetteNoise n;
  EXPECT_TRUE(n.Validate().ok());
  n.erode_px = -1;
  EXPECT_THAT(n.Validate().message(), HasSubstr("erode_px"));
  n = {};
  n.drop_view_probability = 1.0;
  EXPECT_THAT(n.Validate().message(), HasSubstr("drop_view_probability"));
  n = {};
  n.blob_radius_min_px = 5;
  n.blob_radius_max_px = 3;
  EXPECT_THAT(n.Validate().message(), HasSubstr("blob radius"));
  std::mt19937_64 rng(1);
  EXPECT_FALSE(ApplyNoise(Figure(), n, rng).ok());
  EXPECT_FALSE(ApplyNoise(cv::Mat(), {}, rng).ok());
}

TEST(SilhouetteNoise, NoNoiseKeepsTheMask) {
  std::mt19937_64 rng(1);
  const cv::Mat m = Figure();
  auto out = ApplyNoise(m, {}, rng);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(cv::countNonZero(*out != m), 0);
}

TEST(SilhouetteNoise, DilationGrowsAndErosionShrinks) {
  std::mt19937_64 rng(2);
  const cv::Mat m = Figure();
  SilhouetteNoise grow;
  grow.dilate_px = 3;
  SilhouetteNoise shrink;
  shrink.erode_px = 3;
  const cv::Mat big = *ApplyNoise(m, grow, rng), small = *ApplyNoise(m, shrink, rng);
  EXPECT_GT(Area(big), Area(m) + 100);
  EXPECT_LT(Area(small), Area(m) - 100);
  EXPECT_EQ(cv::countNonZero(m & ~big), 0);    // m ⊂ dilated
  EXPECT_EQ(cv::countNonZero(small & ~m), 0);  // eroded ⊂ m
}

TEST(SilhouetteNoise, JitterMovesTheBoundaryButKeepsTheArea) {
  std::mt19937_64 rng(3);
  const cv::Mat m = Figure();
  SilhouetteNoise n;
  n.boundary_jitter_px = 3;
  const cv::Mat j = *ApplyNoise(m, n, rng);
  const int changed = cv::countNonZero(j != m);
  EXPECT_GT(changed, 50);
  EXPECT_NEAR(Area(j), Area(m), 0.15 * Area(m));
  EXPECT_EQ(Components(j), 1);
  // Only pixels near the boundary change: none further than the amplitude (plus a pixel).
  cv::Mat inside, outside;
  cv::distanceTransform(m, inside, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::distanceTransform(255 - m, outside, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  for (int y = 0; y < m.rows; ++y) {
    for (int x = 0; x < m.cols; ++x) {
      if (j.at<uint8_t>(y, x) == m.at<uint8_t>(y, x)) continue;
      ASSERT_LE(std::max(inside.at<float>(y, x), outside.at<float>(y, x)), 3 * 1.5 + 1.5);
    }
  }
}

TEST(SilhouetteNoise, BlobsAddComponentsAndMissingRegionsAddHoles) {
  std::mt19937_64 rng(4);
  const cv::Mat m = Figure();
  ASSERT_EQ(Components(m), 1);
  ASSERT_EQ(Holes(m), 0);
  SilhouetteNoise blobs;
  blobs.spurious_blobs = 3;
  blobs.blob_radius_min_px = 3;
  blobs.blob_radius_max_px = 4;
  const cv::Mat b = *ApplyNoise(m, blobs, rng);
  EXPECT_EQ(Components(b), 4);
  EXPECT_EQ(cv::countNonZero(m & ~b), 0);
  SilhouetteNoise holes;
  holes.missing_regions = 2;
  holes.missing_radius_min_px = 2;
  holes.missing_radius_max_px = 3;
  const cv::Mat h = *ApplyNoise(m, holes, rng);
  EXPECT_GE(Holes(h), 1);  // two disks may overlap into one hole
  EXPECT_LE(Holes(h), 2);
  EXPECT_LT(Area(h), Area(m));
  EXPECT_EQ(cv::countNonZero(h & ~m), 0);
}

TEST(SilhouetteNoise, DeterministicForASeed) {
  SilhouetteNoise n;
  n.dilate_px = 1;
  n.boundary_jitter_px = 2;
  n.spurious_blobs = 2;
  n.missing_regions = 2;
  std::mt19937_64 a(7), b(7), c(8);
  const cv::Mat x = *ApplyNoise(Figure(), n, a), y = *ApplyNoise(Figure(), n, b),
                z = *ApplyNoise(Figure(), n, c);
  EXPECT_EQ(cv::countNonZero(x != y), 0);
  EXPECT_GT(cv::countNonZero(x != z), 0);
}

TEST(SilhouetteNoise, DroppedViews) {
  const CameraRig rig = SmallRig();
  std::mt19937_64 rng(5);
  SilhouetteNoise n;
  n.dropped_views = {"cam01"};
  EXPECT_THAT(*ChooseDroppedViews(rig, n, rng), ElementsAre("cam01"));
  n.dropped_views = {"cam07"};
  auto bad = ChooseDroppedViews(rig, n, rng);
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.status().message(), HasSubstr("cam07"));
  // A high probability drops many views but never all of them.
  n.dropped_views.clear();
  n.drop_view_probability = 0.99;
  int dropped = 0;
  for (int i = 0; i < 50; ++i) {
    auto d = ChooseDroppedViews(rig, n, rng);
    ASSERT_TRUE(d.ok());
    EXPECT_LT(d->size(), 3u);
    dropped += static_cast<int>(d->size());
  }
  EXPECT_GT(dropped, 90);
  n.drop_view_probability = 0;
  EXPECT_TRUE(ChooseDroppedViews(rig, n, rng)->empty());
  // Named cameras may cover the whole rig.
  n.dropped_views = {"cam00", "cam01", "cam02"};
  EXPECT_EQ(ChooseDroppedViews(rig, n, rng)->size(), 3u);
}

TEST(Capture, WriteReadRoundTrip) {
  testing::TempDir dir;
  const std::string folder = dir.File("cap");
  const CameraRig rig = SmallRig();
  ASSERT_TRUE(WriteCaptureRig(folder, rig).ok());
  std::mt19937_64 rng(6);
  SilhouetteNoise n;
  n.boundary_jitter_px = 1.5;
  std::vector<std::vector<cv::Mat>> written;
  for (int f : {0, 1, 7}) {
    std::vector<cv::Mat> masks;
    for (int c = 0; c < 3; ++c) masks.push_back(*ApplyNoise(Figure(), n, rng));
    if (f == 1) masks[2] = cv::Mat();  // dropped
    ASSERT_TRUE(WriteCaptureFrame(folder, rig, f, masks).ok());
    written.push_back(masks);
  }
  CaptureGroundTruth gt;
  gt.source = "test";
  gt.template_vertices = 42;
  gt.noise = n;
  gt.noise_seed = 9;
  FrameGroundTruth g;
  g.frame = 1;
  g.subject = "s0";
  BodyParams p;
  p.body_pose = Eigen::VectorXd::LinSpaced(5, -1, 1);
  p.betas = Eigen::VectorXd::Constant(2, 0.25);
  p.global_orient = {0.1, 0.2, 0.3};
  p.transl = {1, 2, 3};
  g.params = p;
  g.joints = {{"pelvis", Eigen::Vector3d(0, 0, 1)}, {"head", Eigen::Vector3d(0.1, 0, 1.7)}};
  g.vertices_file = "gt/000001.ply";
  g.dropped_views = {"cam02"};
  g.noise_seed = 123456789012345ull;
  gt.frames.push_back(g);
  g.frame = 7;
  g.betas_known = false;
  gt.frames.push_back(g);
  ASSERT_TRUE(WriteGroundTruth(folder + "/ground_truth.json", gt).ok());

  auto cap = ReadCapture(folder, /*load_masks=*/true);
  ASSERT_TRUE(cap.ok()) << cap.status();
  EXPECT_EQ(cap->rig.NumCameras(), 3);
  ASSERT_EQ(cap->frames.size(), 3u);
  EXPECT_EQ(cap->frames[2].frame, 7);
  EXPECT_THAT(cap->frames[1].dropped_views, ElementsAre("cam02"));
  EXPECT_EQ(cap->frames[1].mask_paths[2], "");
  EXPECT_EQ(cap->frames[1].mask_paths[0], CaptureMaskPath(folder, 1, "cam00"));
  EXPECT_TRUE(cap->frames[0].dropped_views.empty());
  for (size_t f = 0; f < 3; ++f) {
    for (size_t c = 0; c < 3; ++c) {
      ASSERT_EQ(cap->frames[f].masks[c].empty(), written[f][c].empty());
      if (written[f][c].empty()) continue;
      EXPECT_EQ(cv::countNonZero(cap->frames[f].masks[c] != written[f][c]), 0);
    }
  }
  ASSERT_TRUE(cap->ground_truth.has_value());
  const CaptureGroundTruth& r = *cap->ground_truth;
  EXPECT_EQ(r.source, "test");
  EXPECT_EQ(r.template_vertices, 42);
  EXPECT_DOUBLE_EQ(r.noise.boundary_jitter_px, 1.5);
  ASSERT_EQ(r.frames.size(), 2u);
  EXPECT_EQ(r.frames[0].noise_seed, 123456789012345ull);
  ASSERT_TRUE(r.frames[0].params.has_value());
  EXPECT_EQ(r.frames[0].params->body_pose, p.body_pose);
  EXPECT_EQ(r.frames[0].params->betas, p.betas);
  EXPECT_EQ(r.frames[0].params->transl, p.transl);
  EXPECT_EQ(r.frames[0].params->global_orient, p.global_orient);
  EXPECT_TRUE(r.frames[0].betas_known);
  EXPECT_FALSE(r.frames[1].betas_known);
  EXPECT_EQ(r.frames[1].params->betas.size(), 0);
  ASSERT_EQ(r.frames[0].joints.size(), 2u);
  EXPECT_EQ(r.frames[0].joints[1].second, Eigen::Vector3d(0.1, 0, 1.7));
  EXPECT_THAT(r.frames[0].dropped_views, ElementsAre("cam02"));
  EXPECT_EQ(r.frames[0].vertices_file, "gt/000001.ply");
}

TEST(Capture, ErrorsNameTheFileAndCamera) {
  testing::TempDir dir;
  const std::string folder = dir.File("cap");
  const CameraRig rig = SmallRig();
  ASSERT_TRUE(WriteCaptureRig(folder, rig).ok());
  std::vector<cv::Mat> masks(3, Figure());
  // Writing a mask of the wrong size names the camera.
  masks[1] = cv::Mat::zeros(10, 10, CV_8UC1);
  absl::Status s = WriteCaptureFrame(folder, rig, 0, masks);
  EXPECT_THAT(s.message(), HasSubstr("cam01"));
  EXPECT_FALSE(WriteCaptureFrame(folder, rig, 0, {Figure()}).ok());
  masks[1] = Figure();
  ASSERT_TRUE(WriteCaptureFrame(folder, rig, 0, masks).ok());
  // A file of the wrong size on disk: the reader names the file and the camera.
  const std::string path = CaptureMaskPath(folder, 0, "cam01");
  cv::imwrite(path, cv::Mat::zeros(20, 30, CV_8UC1));
  auto cap = ReadCapture(folder);
  ASSERT_FALSE(cap.ok());
  EXPECT_THAT(cap.status().message(), HasSubstr(path));
  EXPECT_THAT(cap.status().message(), HasSubstr("cam01"));
  cv::imwrite(path, Figure());
  ASSERT_TRUE(ReadCapture(folder).ok());
  // A PNG that is no camera of the rig.
  cv::imwrite(folder + "/frames/000000/cam9.png", Figure());
  cap = ReadCapture(folder);
  ASSERT_FALSE(cap.ok());
  EXPECT_THAT(cap.status().message(), HasSubstr("cam9"));
  std::filesystem::remove(folder + "/frames/000000/cam9.png");
  // A foreign folder in frames/, and a missing rig.
  std::filesystem::create_directories(folder + "/frames/junk");
  EXPECT_THAT(ReadCapture(folder).status().message(), HasSubstr("junk"));
  EXPECT_THAT(ReadCapture(dir.File("none")).status().message(), HasSubstr("rig.json"));
}

TEST(Motion, WithinLimitsAndSmooth) {
  const Skeleton skel = *Skeleton::Create(HumanJoints());
  for (MotionKind kind : {MotionKind::kWalk, MotionKind::kRandom}) {
    std::mt19937_64 rng(11);
    auto motion = SampleMotion(skel, kind, 40, rng);
    ASSERT_TRUE(motion.ok()) << motion.status();
    ASSERT_EQ(motion->size(), 40u);
    double max_step = 0, range = 0;
    for (size_t f = 0; f < motion->size(); ++f) {
      const BodyParams& p = (*motion)[f];
      ASSERT_EQ(p.body_pose.size(), skel.NumPoseDofs());
      Eigen::VectorXd clamped = p.body_pose;
      skel.ClampToLimits(&clamped);
      EXPECT_EQ(clamped, p.body_pose);
      if (f > 0) {
        max_step =
            std::max(max_step, (p.body_pose - (*motion)[f - 1].body_pose).cwiseAbs().maxCoeff());
        max_step = std::max(max_step, (p.global_orient - (*motion)[f - 1].global_orient).norm());
      }
      range = std::max(range, (p.body_pose - (*motion)[0].body_pose).cwiseAbs().maxCoeff());
    }
    EXPECT_LT(max_step, 0.35) << static_cast<int>(kind);  // radians per frame
    EXPECT_GT(range, 0.3) << static_cast<int>(kind);      // it does move
    std::mt19937_64 again(11);
    EXPECT_EQ((*SampleMotion(skel, kind, 40, again))[17].body_pose, (*motion)[17].body_pose);
  }
  std::mt19937_64 rng(1);
  EXPECT_FALSE(SampleMotion(skel, MotionKind::kWalk, 0, rng).ok());
  // The walk's arms hang 70° down and swing forward and back in the sagittal plane, whatever the
  // rig's rest pose: on an A-pose rig (the MakeHuman one) lowering the shoulder's y DOF by 70°
  // as on the T-pose would put the arms into the body.
  const Skeleton apose = *Skeleton::Create(testing::APoseHumanJoints());
  for (const Skeleton* s : {&skel, &apose}) {
    std::mt19937_64 walk_rng(3);
    auto walk = SampleMotion(*s, MotionKind::kWalk, 24, walk_rng);
    ASSERT_TRUE(walk.ok()) << walk.status();
    double forward = 0, back = 0;
    for (const BodyParams& p : *walk) {
      BodyParams still = p;
      still.global_orient.setZero();
      const SkeletonPose posed = s->Pose(still);
      for (const int j : {kLeftUpperArm, kRightUpperArm}) {
        const double side = j == kLeftUpperArm ? -1.0 : 1.0;
        // In the chest's frame (the walk twists the chest).
        const Eigen::Vector3d bone =
            posed.world_rotations[kChest].transpose() *
            (posed.joint_positions.row(j + 1) - posed.joint_positions.row(j))
                .transpose()
                .normalized();
        EXPECT_NEAR(side * bone.x(), std::cos(70 * std::numbers::pi / 180), 1e-9);  // outside
        forward = std::max(forward, bone.y());
        back = std::min(back, bone.y());
      }
    }
    EXPECT_GT(forward, 0.35);  // sin(70°)·sin(25°) at the top of the swing
    EXPECT_LT(back, -0.35);
  }
  EXPECT_FALSE(ParseMotionKind("dance").ok());
  // Walking needs the human skeleton's joints.
  std::vector<Joint> chain(2);
  chain[0].name = "root";
  chain[1].name = "tip";
  chain[1].parent = 0;
  chain[1].dofs = {{0, -1, 1}};
  const Skeleton tube = *Skeleton::Create(chain);
  EXPECT_THAT(SampleMotion(tube, MotionKind::kWalk, 3, rng).status().message(), HasSubstr("l_"));
  EXPECT_TRUE(SampleMotion(tube, MotionKind::kRandom, 3, rng).ok());
}

TEST(Placement, VolumeCentreAndStandingOffset) {
  const CameraRig rig = MakeRingRig(5, 3.0, 1.5, Eigen::Vector3d(0.3, -0.2, 1.0), 160, 120, 60);
  const Eigen::Vector3d c = CaptureVolumeCentre(rig);
  EXPECT_NEAR((c - Eigen::Vector3d(0.3, -0.2, 0)).norm(), 0, 1e-9);
  Vertices v(3, 3);
  v << 1, 1, 0.5, 3, 1, 2.0, 2, 4, 1.0;
  const Eigen::Vector3d d = StandingOffset(v, c);
  Vertices placed = v.rowwise() + d.transpose();
  EXPECT_NEAR(placed.col(2).minCoeff(), 0, 1e-12);
  EXPECT_NEAR(placed.col(0).mean(), 0.3, 1e-12);
  EXPECT_NEAR(placed.col(1).mean(), -0.2, 1e-12);
}

}  // namespace
}  // namespace scape
