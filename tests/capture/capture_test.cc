#include "core/capture/capture.h"

#include <cmath>
#include <filesystem>
#include <numbers>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/body/human_skeleton.h"
#include "core/camera/rig_io.h"
#include "core/synth/noise.h"
#include "tests/testing/test_util.h"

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

CameraRig SmallRig() {
  return MakeRingRig(3, 3.0, 1.5, Eigen::Vector3d(0, 0, 0.9), 160, 120, 60.0);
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

}  // namespace
}  // namespace scape
