#include "core/silhouette/silhouette.h"

#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/testing/test_util.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

cv::Mat Disk(int w, int h, cv::Point c, int r) {
  cv::Mat m = cv::Mat::zeros(h, w, CV_8UC1);
  cv::circle(m, c, r, cv::Scalar(255), cv::FILLED);
  return m;
}

Camera Cam(int w, int h) {
  Camera c;
  c.name = "c0";
  c.width = w;
  c.height = h;
  return c;
}

TEST(Silhouette, IdenticalMasksCostNothing) {
  const cv::Mat m = Disk(160, 120, {80, 60}, 30);
  const ObservedSilhouette obs = ObservedSilhouette::FromMask(m);
  cv::Mat scratch;
  const SilhouetteScore s = ScoreSilhouette(m, obs, {}, &scratch);
  EXPECT_DOUBLE_EQ(s.cost, 0.0);
  EXPECT_DOUBLE_EQ(s.precision, 1.0);
  EXPECT_DOUBLE_EQ(s.recall, 1.0);
}

TEST(Silhouette, CostGrowsWithMisalignmentAndIsAsymmetric) {
  const ObservedSilhouette obs = ObservedSilhouette::FromMask(Disk(160, 120, {80, 60}, 30));
  cv::Mat scratch;
  double last = 0;
  for (int shift : {2, 5, 10, 20}) {
    const double c = ScoreSilhouette(Disk(160, 120, {80 + shift, 60}, 30), obs, {}, &scratch).cost;
    EXPECT_GT(c, last);
    last = c;
  }
  // A hypothesis 5 px wider than the image costs more than one 5 px narrower (a = 0.75 > 0.5):
  // spilling out of the image silhouette is what clothing cannot explain.
  const SilhouetteScore wide = ScoreSilhouette(Disk(160, 120, {80, 60}, 35), obs, {}, &scratch);
  const SilhouetteScore narrow = ScoreSilhouette(Disk(160, 120, {80, 60}, 25), obs, {}, &scratch);
  EXPECT_GT(wide.cost, 2.0 * narrow.cost);
  EXPECT_NEAR(wide.recall, 1.0, 1e-9);
  EXPECT_LT(wide.precision, 0.8);
  EXPECT_NEAR(narrow.precision, 1.0, 1e-9);
  EXPECT_LT(narrow.recall, 0.75);
  // Eq. 5 by hand for the wide disk: a · Σ_{F_H} C_I / |pixels| (C_H is 0 on F_I ⊂ F_H).
  const cv::Mat h = Disk(160, 120, {80, 60}, 35);
  double sum = 0;
  for (int r = 0; r < 120; ++r)
    for (int c = 0; c < 160; ++c)
      if (h.at<uint8_t>(r, c)) sum += obs.distance.at<float>(r, c);
  EXPECT_NEAR(wide.cost, 0.75 * sum / (160 * 120), 1e-9);
  // Views are averaged.
  std::vector<cv::Mat> scratch_views;
  std::vector<SilhouetteScore> per_view;
  const double mean = ScoreViews({h, obs.mask}, {obs, obs}, {}, &scratch_views, &per_view);
  EXPECT_NEAR(mean, wide.cost / 2, 1e-12);
  ASSERT_EQ(per_view.size(), 2u);
  EXPECT_DOUBLE_EQ(per_view[1].cost, 0.0);
  EXPECT_DOUBLE_EQ(MeanOf(per_view, &SilhouetteScore::cost), mean);
  EXPECT_DOUBLE_EQ(MeanOf(per_view, &SilhouetteScore::recall),
                   (per_view[0].recall + per_view[1].recall) / 2);
  EXPECT_EQ(MeanOf({}, &SilhouetteScore::precision), 0.0);
}

TEST(Silhouette, ChamferDistanceIsEuclideanAndZeroInside) {
  cv::Mat m = cv::Mat::zeros(50, 60, CV_8UC1);
  m.at<uint8_t>(10, 20) = 255;
  const cv::Mat d = ChamferDistance(m);
  EXPECT_FLOAT_EQ(d.at<float>(10, 20), 0.0f);
  EXPECT_NEAR(d.at<float>(13, 24), 5.0f, 1e-3);
  EXPECT_NEAR(d.at<float>(40, 20), 30.0f, 1e-3);
  const cv::Mat empty = ChamferDistance(cv::Mat::zeros(30, 40, CV_8UC1));
  EXPECT_FLOAT_EQ(empty.at<float>(5, 5), 50.0f);
}

TEST(Silhouette, OutlineIsHalfAPixelOutsideTheForegroundWithOutwardNormals) {
  cv::Mat m = cv::Mat::zeros(40, 50, CV_8UC1);
  m(cv::Rect(10, 12, 20, 8)).setTo(255);  // columns 10..29, rows 12..19
  const ObservedOutline o = ObservedOutline::FromMask(m);
  ASSERT_EQ(o.sdf.type(), CV_32F);
  EXPECT_FLOAT_EQ(o.sdf.at<float>(12, 10), -0.5f);  // a corner pixel inside
  EXPECT_FLOAT_EQ(o.sdf.at<float>(15, 9), 0.5f);    // next to the left side, outside
  EXPECT_FLOAT_EQ(o.sdf.at<float>(15, 5), 4.5f);
  EXPECT_FLOAT_EQ(o.sdf.at<float>(15, 12), -2.5f);
  // One point per pixel of perimeter, each where the signed distance is 0, normal outward.
  ASSERT_EQ(o.points.size(), 2u * (20 + 8));
  ASSERT_EQ(o.normals.size(), o.points.size());
  const Eigen::Vector2f centre(19.5f, 15.5f);
  for (size_t i = 0; i < o.points.size(); ++i) {
    EXPECT_NEAR(SampleSdf(o.sdf, o.points[i].x(), o.points[i].y()), 0.0f, 1e-5f);
    EXPECT_NEAR(o.normals[i].norm(), 1.0f, 1e-5f);
    EXPECT_GT(o.normals[i].dot(o.points[i] - centre), 0.0f) << i;
  }
  // The gradient of the bilinear field: 1 per pixel across the left side.
  Eigen::Vector2f g;
  EXPECT_NEAR(SampleSdf(o.sdf, 7.25f, 15.0f, &g), 2.25f, 1e-5f);
  EXPECT_NEAR(g.x(), -1.0f, 1e-5f);
  EXPECT_NEAR(g.y(), 0.0f, 1e-5f);
  // No foreground: the image diagonal everywhere and no outline.
  const ObservedOutline empty = ObservedOutline::FromMask(cv::Mat::zeros(40, 50, CV_8UC1));
  EXPECT_TRUE(empty.points.empty());
  EXPECT_NEAR(empty.sdf.at<float>(3, 3), std::hypot(50.0f, 40.0f), 1e-3f);
}

TEST(Silhouette, LoadsThresholdsAndChecksTheCameraSize) {
  testing::TempDir dir;
  cv::Mat rgb(40, 50, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::rectangle(rgb, cv::Rect(10, 5, 20, 10), cv::Scalar(250, 250, 250), cv::FILLED);
  rgb.at<cv::Vec3b>(30, 40) = cv::Vec3b(100, 100, 100);  // grey below the threshold
  ASSERT_TRUE(cv::imwrite(dir.File("m.png"), rgb));
  auto mask = LoadSilhouette(dir.File("m.png"), Cam(50, 40));
  ASSERT_TRUE(mask.ok()) << mask.status();
  EXPECT_EQ(mask->type(), CV_8UC1);
  EXPECT_EQ(cv::countNonZero(*mask), 200);
  EXPECT_EQ(mask->at<uint8_t>(30, 40), 0);
  auto wrong = LoadSilhouette(dir.File("m.png"), Cam(64, 48));
  ASSERT_FALSE(wrong.ok());
  EXPECT_THAT(std::string(wrong.status().message()),
              HasSubstr("50x40 pixels, camera 'c0' is 64x48"));
  auto missing = LoadSilhouette(dir.File("none.png"), Cam(50, 40));
  ASSERT_FALSE(missing.ok());
  EXPECT_THAT(std::string(missing.status().message()), HasSubstr("none.png"));
}

TEST(Silhouette, DecodesPngBytesAndRejectsBadOnes) {
  cv::Mat grey = Disk(32, 24, {16, 12}, 6);
  std::vector<uchar> png;
  ASSERT_TRUE(cv::imencode(".png", grey, png));
  const std::string bytes(png.begin(), png.end());
  auto ok = DecodeSilhouette(bytes, Cam(32, 24), "frame 3 view c0", true);
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_EQ(cv::countNonZero(*ok), cv::countNonZero(grey));
  auto bad = DecodeSilhouette("not a png", Cam(32, 24), "frame 3 view c0", true);
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("frame 3 view c0: not a decodable"));
  cv::Mat colour;
  cv::cvtColor(grey, colour, cv::COLOR_GRAY2BGR);
  ASSERT_TRUE(cv::imencode(".png", colour, png));
  auto rgb = DecodeSilhouette(std::string(png.begin(), png.end()), Cam(32, 24), "v", true);
  ASSERT_FALSE(rgb.ok());
  EXPECT_THAT(std::string(rgb.status().message()), HasSubstr("single-channel"));
  // A PNG whose header declares 100000 × 100000 pixels is refused before it is decoded.
  std::string bomb = bytes;
  for (const size_t at : {16u, 20u}) {
    const uint32_t v = 100000;
    for (int i = 0; i < 4; ++i) bomb[at + i] = static_cast<char>((v >> (24 - 8 * i)) & 0xff);
  }
  auto huge = DecodeSilhouette(bomb, Cam(32, 24), "v", true);
  ASSERT_FALSE(huge.ok());
  EXPECT_THAT(std::string(huge.status().message()), HasSubstr("v: 100000x100000 pixels, camera"));
}

TEST(Silhouette, BackgroundSubtractionFindsTheSubject) {
  std::mt19937 rng(4);
  cv::Mat plate(120, 160, CV_8UC3);
  cv::randu(plate, cv::Scalar(40, 40, 40), cv::Scalar(90, 90, 90));
  cv::Mat frame = plate.clone();
  cv::Mat noise(plate.size(), CV_8UC3);
  cv::randu(noise, cv::Scalar(0, 0, 0), cv::Scalar(6, 6, 6));
  frame += noise;
  const cv::Rect person(60, 20, 30, 80);
  cv::rectangle(frame, person, cv::Scalar(200, 60, 30), cv::FILLED);
  frame.at<cv::Vec3b>(5, 5) = cv::Vec3b(255, 255, 255);  // a speck the cleaning removes
  auto mask = SubtractBackground(frame, plate);
  ASSERT_TRUE(mask.ok()) << mask.status();
  cv::Mat truth = cv::Mat::zeros(plate.size(), CV_8UC1);
  cv::rectangle(truth, person, cv::Scalar(255), cv::FILLED);
  cv::Mat inter, uni;
  cv::bitwise_and(*mask, truth, inter);
  cv::bitwise_or(*mask, truth, uni);
  EXPECT_GT(static_cast<double>(cv::countNonZero(inter)) / cv::countNonZero(uni), 0.95);
  EXPECT_EQ(mask->at<uint8_t>(5, 5), 0);
  EXPECT_FALSE(SubtractBackground(frame, plate(cv::Rect(0, 0, 10, 10)).clone()).ok());
}

TEST(Silhouette, PyramidHalvesAndOverlayColours) {
  const cv::Mat m = Disk(160, 120, {80, 60}, 30);
  const cv::Mat half = DownsampleSilhouette(m, 1), quarter = DownsampleSilhouette(m, 2);
  EXPECT_EQ(half.size(), cv::Size(80, 60));
  EXPECT_EQ(quarter.size(), cv::Size(40, 30));
  EXPECT_NEAR(cv::countNonZero(half), cv::countNonZero(m) / 4.0, 0.05 * cv::countNonZero(m) / 4);
  const cv::Mat h = Disk(160, 120, {90, 60}, 30);
  const cv::Mat o = SilhouetteOverlay(h, m);
  EXPECT_EQ(o.at<cv::Vec3b>(60, 80), cv::Vec3b(0, 220, 255));  // both: yellow
  EXPECT_EQ(o.at<cv::Vec3b>(60, 52), cv::Vec3b(0, 0, 230));    // image only: red
  EXPECT_EQ(o.at<cv::Vec3b>(60, 118), cv::Vec3b(230, 60, 0));  // model only: blue
  EXPECT_EQ(o.at<cv::Vec3b>(2, 2), cv::Vec3b(0, 0, 0));
}

}  // namespace
}  // namespace scape
