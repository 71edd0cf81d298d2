#include "core/synth/noise.h"

#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "core/camera/rig_transforms.h"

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

}  // namespace
}  // namespace scape
