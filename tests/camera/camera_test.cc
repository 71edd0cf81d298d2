#include "core/camera/camera.h"

#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_replace.h"
#include "core/camera/rig_io.h"
#include "tests/testing/test_util.h"

namespace scape {
namespace {

using ::scape::testing::SharedDir;
using ::scape::testing::TempDir;
using ::scape::testing::WriteText;
using ::testing::HasSubstr;

double Uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

Eigen::Matrix3d RandomRotation(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
}

// A camera with zero skew (as cv::projectPoints has none), random distortion and pose.
Camera RandomCamera(std::mt19937_64& rng, const std::string& name, bool with_distortion = true) {
  Camera c;
  c.name = name;
  c.width = 640 + 2 * static_cast<int>(Uniform(rng, 0, 200));
  c.height = 480 + 2 * static_cast<int>(Uniform(rng, 0, 100));
  c.K << Uniform(rng, 400, 1200), 0, Uniform(rng, 0.4, 0.6) * c.width, 0, Uniform(rng, 400, 1200),
      Uniform(rng, 0.4, 0.6) * c.height, 0, 0, 1;
  if (with_distortion) {
    c.dist << Uniform(rng, -0.3, 0.3), Uniform(rng, -0.1, 0.1), Uniform(rng, -0.01, 0.01),
        Uniform(rng, -0.01, 0.01), Uniform(rng, -0.05, 0.05);
  }
  c.cam_from_world.rotation = RandomRotation(rng);
  c.cam_from_world.translation =
      Eigen::Vector3d(Uniform(rng, -1, 1), Uniform(rng, -1, 1), Uniform(rng, -1, 1));
  return c;
}

// A world point in front of `c`, at normalised image coordinates within ±0.6 and depth 1..6 m.
Eigen::Vector3d PointInFront(std::mt19937_64& rng, const Camera& c) {
  const double z = Uniform(rng, 1.0, 6.0);
  const Eigen::Vector3d x_cam(Uniform(rng, -0.6, 0.6) * z, Uniform(rng, -0.6, 0.6) * z, z);
  return c.cam_from_world.Inverse() * x_cam;
}

CameraRig RandomRig(std::mt19937_64& rng, int count) {
  CameraRig rig;
  for (int i = 0; i < count; ++i) {
    rig.cameras.push_back(RandomCamera(rng, absl::StrFormat("cam%02d", i)));
  }
  rig.up = Eigen::Vector3d(Uniform(rng, -1, 1), Uniform(rng, -1, 1), 1.0).normalized();
  return rig;
}

std::vector<cv::Point2d> CvProject(const Camera& c, const std::vector<Eigen::Vector3d>& points) {
  std::vector<cv::Point3d> object;
  for (const Eigen::Vector3d& p : points) object.emplace_back(p.x(), p.y(), p.z());
  cv::Mat R(3, 3, CV_64F), rvec, K(3, 3, CV_64F), dist(1, 5, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int col = 0; col < 3; ++col) {
      R.at<double>(r, col) = c.cam_from_world.rotation(r, col);
      K.at<double>(r, col) = c.K(r, col);
    }
  }
  for (int i = 0; i < 5; ++i) dist.at<double>(0, i) = c.dist[i];
  cv::Rodrigues(R, rvec);
  const Eigen::Vector3d& t = c.cam_from_world.translation;
  const cv::Mat tvec = (cv::Mat_<double>(3, 1) << t.x(), t.y(), t.z());
  std::vector<cv::Point2d> pixels;
  cv::projectPoints(object, rvec, tvec, K, dist, pixels);
  return pixels;
}

void ExpectRigsNear(const CameraRig& a, const CameraRig& b, double tol) {
  ASSERT_EQ(a.NumCameras(), b.NumCameras());
  EXPECT_LT((a.up - b.up).cwiseAbs().maxCoeff(), tol);
  for (int i = 0; i < a.NumCameras(); ++i) {
    const Camera& x = a.cameras[i];
    const Camera& y = b.cameras[i];
    SCOPED_TRACE(x.name);
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.width, y.width);
    EXPECT_EQ(x.height, y.height);
    EXPECT_LT((x.K - y.K).cwiseAbs().maxCoeff(), tol * x.K.cwiseAbs().maxCoeff());
    EXPECT_LT((x.dist - y.dist).cwiseAbs().maxCoeff(), tol);
    const Rigid3d& xt = x.cam_from_world;
    const Rigid3d& yt = y.cam_from_world;
    EXPECT_LT((xt.rotation - yt.rotation).cwiseAbs().maxCoeff(), tol);
    EXPECT_LT((xt.translation - yt.translation).cwiseAbs().maxCoeff(), tol);
  }
}

// The text of a K + dist + [R|t] block (thu-wd layout) for `c` with `num_dist` coefficients.
std::string KRtBlock(const Camera& c, int num_dist) {
  std::string out = c.name + "\n";
  for (int r = 0; r < 3; ++r) {
    absl::StrAppendFormat(&out, "%.17g %.17g %.17g\n", c.K(r, 0), c.K(r, 1), c.K(r, 2));
  }
  for (int i = 0; i < num_dist; ++i) absl::StrAppendFormat(&out, "%.17g ", c.dist[i]);
  if (num_dist > 0) out += "\n";
  for (int r = 0; r < 3; ++r) {
    const Rigid3d& T = c.cam_from_world;
    absl::StrAppendFormat(&out, "%.17g %.17g %.17g %.17g\n", T.rotation(r, 0), T.rotation(r, 1),
                          T.rotation(r, 2), T.translation[r]);
  }
  return out + "\n";
}

// ---------------------------------------------------------------------------------------------

TEST(CameraProjectionTest, MatchesCvProjectPoints) {
  std::mt19937_64 rng(11);
  double max_diff = 0.0;
  for (int trial = 0; trial < 30; ++trial) {
    const Camera c = RandomCamera(rng, "cam", /*with_distortion=*/trial > 0);
    std::vector<Eigen::Vector3d> points;
    for (int i = 0; i < 200; ++i) points.push_back(PointInFront(rng, c));
    const std::vector<cv::Point2d> expected = CvProject(c, points);
    Vertices world(points.size(), 3);
    for (size_t i = 0; i < points.size(); ++i) world.row(i) = points[i].transpose();
    Pixels pixels;
    Eigen::VectorXd depths;
    ProjectPoints(c, world, &pixels, &depths);
    ASSERT_EQ(pixels.rows(), static_cast<Eigen::Index>(points.size()));
    for (size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector2d uv = c.Project(points[i]);
      max_diff =
          std::max({max_diff, std::abs(uv.x() - expected[i].x), std::abs(uv.y() - expected[i].y)});
      EXPECT_NEAR(pixels(i, 0), uv.x(), 1e-9);
      EXPECT_NEAR(pixels(i, 1), uv.y(), 1e-9);
      EXPECT_NEAR(depths[i], c.Depth(points[i]), 1e-12);
    }
  }
  EXPECT_LT(max_diff, 1e-6);
}

TEST(CameraProjectionTest, SkewShiftsUByTimesDistortedY) {
  std::mt19937_64 rng(12);
  Camera c = RandomCamera(rng, "cam");
  Camera skewed = c;
  skewed.K(0, 1) = -1.5;
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d p = PointInFront(rng, c);
    const Eigen::Vector2d uv = c.Project(p);
    const Eigen::Vector2d uv_s = skewed.Project(p);
    const double y_d = (uv.y() - c.K(1, 2)) / c.K(1, 1);
    EXPECT_NEAR(uv_s.x(), uv.x() - 1.5 * y_d, 1e-9);
    EXPECT_EQ(uv_s.y(), uv.y());
  }
}

TEST(CameraProjectionTest, JacobianMatchesCentralDifferences) {
  std::mt19937_64 rng(13);
  double max_error = 0.0, max_entry = 0.0;
  for (int trial = 0; trial < 20; ++trial) {
    Camera c = RandomCamera(rng, "cam", /*with_distortion=*/trial > 0);
    c.K(0, 1) = Uniform(rng, -2, 2);
    for (int i = 0; i < 50; ++i) {
      const Eigen::Vector3d p = PointInFront(rng, c);
      const Eigen::Matrix<double, 2, 3> j = c.ProjectJacobian(p);
      for (int a = 0; a < 3; ++a) {
        constexpr double kStep = 1e-6;  // metres
        Eigen::Vector3d plus = p, minus = p;
        plus[a] += kStep;
        minus[a] -= kStep;
        const Eigen::Vector2d fd = (c.Project(plus) - c.Project(minus)) / (2 * kStep);
        max_error = std::max(max_error, (j.col(a) - fd).cwiseAbs().maxCoeff());
        max_entry = std::max(max_entry, fd.cwiseAbs().maxCoeff());
      }
    }
  }
  EXPECT_GT(max_entry, 100.0);  // pixels per metre: the test moves the image
  EXPECT_LT(max_error, 1e-4 * max_entry);
}

TEST(CameraProjectionTest, ScaledMapsPixelCentres) {
  std::mt19937_64 rng(13);
  Camera c = RandomCamera(rng, "cam");
  c.K(0, 1) = 0.7;
  c.width = 641;
  c.height = 480;
  const Camera half = c.Scaled(0.5);
  EXPECT_EQ(half.width, 321);
  EXPECT_EQ(half.height, 240);
  EXPECT_EQ(half.cam_from_world.rotation, c.cam_from_world.rotation);
  EXPECT_EQ(half.dist, c.dist);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d p = PointInFront(rng, c);
    const Eigen::Vector2d uv = c.Project(p);
    const Eigen::Vector2d expected = (uv.array() + 0.5) / 2.0 - 0.5;
    EXPECT_LT((half.Project(p) - expected).norm(), 1e-9);
  }
  // The top-left pixel's outer corner (−0.5, −0.5) stays put.
  const Camera twice = c.Scaled(2.0);
  EXPECT_NEAR(((c.K(0, 2) + 0.5) * 2.0 - 0.5), twice.K(0, 2), 1e-12);
  EXPECT_EQ(twice.width, 1282);
}

// ---------------------------------------------------------------------------------------------

TEST(CameraOpenCvIoTest, RoundTrip) {
  std::mt19937_64 rng(21);
  const CameraRig rig = RandomRig(rng, 4);
  TempDir dir;
  ASSERT_TRUE(WriteOpenCvRig(rig, dir.File("intri.yml"), dir.File("extri.yml")).ok());
  const auto read = ReadOpenCvRig(dir.File("intri.yml"), dir.File("extri.yml"));
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectRigsNear(rig, *read, 1e-12);
}

TEST(CameraOpenCvIoTest, RejectsNamesThatAreNotKeys) {
  std::mt19937_64 rng(22);
  CameraRig rig = RandomRig(rng, 2);
  rig.cameras[1].name = "cam 1:x";
  TempDir dir;
  const absl::Status s = WriteOpenCvRig(rig, dir.File("intri.yml"), dir.File("extri.yml"));
  EXPECT_FALSE(s.ok());
  EXPECT_THAT(std::string(s.message()), HasSubstr("'cam 1:x'"));
}

// EasyMocap-style files for one camera "01" with `dist` (a data list) and optional H_/W_.
std::string IntriText(const std::string& dist, int dist_rows, int dist_cols, bool with_size) {
  std::string out = absl::StrCat(
      "%YAML:1.0\n---\nnames:\n   - \"01\"\nK_01: !!opencv-matrix\n   rows: 3\n   cols: 3\n",
      "   dt: d\n   data: [ 1000., 0., 511.5, 0., 990., 383.5, 0., 0., 1. ]\n",
      "dist_01: !!opencv-matrix\n   rows: ", dist_rows, "\n   cols: ", dist_cols,
      "\n   dt: d\n   data: [ ", dist, " ]\n");
  if (with_size) out += "H_01: 768\nW_01: 1024\n";
  return out;
}

std::string ExtriText(bool with_rvec, bool with_rot, double rot_angle = 0.1) {
  std::string out = "%YAML:1.0\n---\nnames:\n   - \"01\"\n";
  if (with_rvec) {
    out += "R_01: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ 0., 0., 0.1 ]\n";
  }
  if (with_rot) {
    const double c = std::cos(rot_angle), s = std::sin(rot_angle);
    absl::StrAppendFormat(&out,
                          "Rot_01: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ "
                          "%.17g, %.17g, 0., %.17g, %.17g, 0., 0., 0., 1. ]\n",
                          c, -s, s, c);
  }
  out += "T_01: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ 0.1, -0.2, 3.5 ]\n";
  return out;
}

TEST(CameraOpenCvIoTest, ParsesCrlfFiles) {
  TempDir dir;
  WriteText(dir.File("intri.yml"),
            absl::StrReplaceAll(IntriText("0.1, -0.05, 0.001, 0.002, 0.01", 1, 5, true),
                                {{"\n", "\r\n"}}));
  WriteText(dir.File("extri.yml"), absl::StrReplaceAll(ExtriText(true, false), {{"\n", "\r\n"}}));
  const auto rig = ReadOpenCvRig(dir.File("intri.yml"), dir.File("extri.yml"));
  ASSERT_TRUE(rig.ok()) << rig.status();
  ASSERT_EQ(rig->NumCameras(), 1);
  const Camera& c = rig->cameras[0];
  EXPECT_EQ(c.name, "01");
  EXPECT_EQ(c.width, 1024);
  EXPECT_EQ(c.height, 768);
  EXPECT_EQ(c.K(1, 1), 990.0);
  EXPECT_EQ(c.dist[4], 0.01);
  EXPECT_NEAR(c.cam_from_world.rotation(1, 0), std::sin(0.1), 1e-15);
  EXPECT_EQ(c.cam_from_world.translation.z(), 3.5);
  EXPECT_EQ(rig->up, Eigen::Vector3d::UnitZ());
}

TEST(CameraOpenCvIoTest, ParsesFilesWithoutYamlHeader) {
  TempDir dir;
  std::string intri = IntriText("0.1, -0.05, 0.001, 0.002", 1, 4, true);
  std::string extri = ExtriText(true, true);
  WriteText(dir.File("intri.yml"), intri.substr(intri.find("names")));
  WriteText(dir.File("extri.yml"), absl::StrReplaceAll(extri, {{"%YAML:1.0", "%YAML 1.2"}}));
  const auto rig = ReadOpenCvRig(dir.File("intri.yml"), dir.File("extri.yml"));
  ASSERT_TRUE(rig.ok()) << rig.status();
  EXPECT_EQ(rig->cameras[0].K(0, 0), 1000.0);
}

TEST(CameraOpenCvIoTest, MissingSizeNeedsDefault) {
  TempDir dir;
  WriteText(dir.File("intri.yml"), IntriText("0.1, -0.05, 0.001, 0.002, 0.01", 1, 5, false));
  WriteText(dir.File("extri.yml"), ExtriText(true, false));
  const auto without = ReadOpenCvRig(dir.File("intri.yml"), dir.File("extri.yml"));
  ASSERT_FALSE(without.ok());
  EXPECT_THAT(std::string(without.status().message()), HasSubstr("camera '01'"));
  EXPECT_THAT(std::string(without.status().message()), HasSubstr("H_01"));
  const auto with =
      ReadOpenCvRig(dir.File("intri.yml"), dir.File("extri.yml"), cv::Size(1280, 720));
  ASSERT_TRUE(with.ok()) << with.status();
  EXPECT_EQ(with->cameras[0].width, 1280);
  EXPECT_EQ(with->cameras[0].height, 720);
}

TEST(CameraOpenCvIoTest, DistortionOfFourOrFiveValues) {
  TempDir dir;
  WriteText(dir.File("extri.yml"), ExtriText(true, false));
  WriteText(dir.File("intri.yml"), IntriText("0.1, -0.05, 0.001, 0.002", 4, 1, true));
  auto rig = ReadOpenCvRig(dir.File("intri.yml"), dir.File("extri.yml"));
  ASSERT_TRUE(rig.ok()) << rig.status();
  EXPECT_EQ(rig->cameras[0].dist,
            (Eigen::Matrix<double, 5, 1>() << 0.1, -0.05, 0.001, 0.002, 0).finished());
  WriteText(dir.File("intri.yml"), IntriText("0.1, -0.05, 0.001, 0.002, 0.3", 5, 1, true));
  rig = ReadOpenCvRig(dir.File("intri.yml"), dir.File("extri.yml"));
  ASSERT_TRUE(rig.ok()) << rig.status();
  EXPECT_EQ(rig->cameras[0].dist[4], 0.3);
  WriteText(dir.File("intri.yml"), IntriText("0.1, -0.05, 0.001", 1, 3, true));
  rig = ReadOpenCvRig(dir.File("intri.yml"), dir.File("extri.yml"));
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(std::string(rig.status().message()), HasSubstr("dist_01"));
}

TEST(CameraOpenCvIoTest, RvecAndRotMustAgree) {
  TempDir dir;
  WriteText(dir.File("intri.yml"), IntriText("0, 0, 0, 0, 0", 1, 5, true));
  WriteText(dir.File("extri.yml"), ExtriText(true, true, 0.1));
  auto rig = ReadOpenCvRig(dir.File("intri.yml"), dir.File("extri.yml"));
  EXPECT_TRUE(rig.ok()) << rig.status();
  WriteText(dir.File("extri.yml"), ExtriText(true, true, 0.12));
  rig = ReadOpenCvRig(dir.File("intri.yml"), dir.File("extri.yml"));
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(std::string(rig.status().message()), HasSubstr("camera '01'"));
  EXPECT_THAT(std::string(rig.status().message()), HasSubstr("disagree"));
  // Rot_ alone is enough.
  WriteText(dir.File("extri.yml"), ExtriText(false, true, 0.12));
  rig = ReadOpenCvRig(dir.File("intri.yml"), dir.File("extri.yml"));
  ASSERT_TRUE(rig.ok()) << rig.status();
  EXPECT_NEAR(rig->cameras[0].cam_from_world.rotation(1, 0), std::sin(0.12), 1e-15);
}

TEST(CameraOpenCvIoTest, UnreadableFilesNameTheFile) {
  TempDir dir;
  WriteText(dir.File("intri.yml"), "%YAML:1.0\n---\nnames: [ \"a\"\nK_a: {{{\n");
  WriteText(dir.File("extri.yml"), ExtriText(true, false));
  auto rig = ReadOpenCvRig(dir.File("intri.yml"), dir.File("extri.yml"));
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(std::string(rig.status().message()), HasSubstr(dir.File("intri.yml")));
  rig = ReadOpenCvRig(dir.File("nothere.yml"), dir.File("extri.yml"));
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(std::string(rig.status().message()), HasSubstr("nothere.yml"));
}

// ---------------------------------------------------------------------------------------------

TEST(CameraJsonTest, RoundTripIsExact) {
  std::mt19937_64 rng(31);
  const CameraRig rig = RandomRig(rng, 3);
  const auto read = RigFromJsonString(RigToJsonString(rig));
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectRigsNear(rig, *read, 1e-300);
  TempDir dir;
  ASSERT_TRUE(WriteRigJson(rig, dir.File("rig.json")).ok());
  const auto from_file = ReadRigJson(dir.File("rig.json"));
  ASSERT_TRUE(from_file.ok()) << from_file.status();
  ExpectRigsNear(rig, *from_file, 1e-300);
}

TEST(CameraJsonTest, ErrorsNameTheField) {
  const std::string good = R"({"up": [0, 0, 1], "cameras": [
    {"name": "a", "width": 640, "height": 480, "K": [500, 0, 320, 0, 500, 240, 0, 0, 1],
     "dist": [0, 0, 0, 0], "R": [1, 0, 0, 0, 1, 0, 0, 0, 1], "t": [0, 0, 2]},
    {"name": "b", "width": 640, "height": 480, "K": [500, 0, 320, 0, 500, 240, 0, 0, 1],
     "dist": [0, 0, 0, 0, 0], "R": [1, 0, 0, 0, 1, 0, 0, 0, 1], "t": [0, 0, 3]}]})";
  ASSERT_TRUE(RigFromJsonString(good).ok()) << RigFromJsonString(good).status();
  struct Case {
    std::string from, to, expected;
  };
  const std::vector<Case> cases = {
      {R"("K": [500, 0, 320, 0, 500, 240, 0, 0, 1],
     "dist": [0, 0, 0, 0, 0])",
       R"("K": [500, 0, 320, 0, 500, 240, 0, 0],
     "dist": [0, 0, 0, 0, 0])",
       "cameras[1].K: expected 9 numbers (got 8)"},
      {R"("t": [0, 0, 2])", R"("t": [0, "x", 2])", "cameras[0].t[1]: expected a number"},
      {R"("t": [0, 0, 2])", R"("tt": [0, 0, 2])", "cameras[0].t: missing"},
      {R"("name": "b", "width": 640)", R"("name": "b", "width": 64.5)",
       "cameras[1].width: expected an integer"},
      {R"("name": "b")", R"("name": "a")", "camera 'a': name: duplicates camera 0"},
      {R"("dist": [0, 0, 0, 0],)", R"("dist": [0, 0, 0],)", "cameras[0].dist: expected 4 or 5"},
      {R"("up": [0, 0, 1])", R"("up": [0, 0, 2])", "rig: up: must be a finite unit vector"},
      {R"("t": [0, 0, 2]})", R"("t": [0, 0, 2]} oops)", "rig JSON: cannot parse"},
  };
  for (const Case& c : cases) {
    std::string text = good;
    const size_t at = text.find(c.from);
    ASSERT_NE(at, std::string::npos) << c.from;
    text.replace(at, c.from.size(), c.to);
    const auto rig = RigFromJsonString(text);
    ASSERT_FALSE(rig.ok()) << c.expected;
    EXPECT_THAT(std::string(rig.status().message()), HasSubstr(c.expected));
  }
}

// ---------------------------------------------------------------------------------------------

TEST(CameraProjectionRigTest, DecomposesProjectionMatrices) {
  std::mt19937_64 rng(41);
  TempDir dir;
  std::vector<Camera> cameras;
  std::string text = "# P blocks\n";
  for (int i = 0; i < 6; ++i) {
    Camera c = RandomCamera(rng, absl::StrCat("view", i), /*with_distortion=*/false);
    c.width = 1000;
    c.height = 800;
    c.K(0, 2) = Uniform(rng, 400, 600);
    c.K(1, 2) = Uniform(rng, 300, 500);
    c.K(0, 1) = Uniform(rng, -2, 2);
    Eigen::Matrix<double, 3, 4> Rt;
    Rt << c.cam_from_world.rotation, c.cam_from_world.translation;
    // Any non-zero scale, negative ones included.
    const double lambda = (i % 2 == 0 ? 1.0 : -1.0) * Uniform(rng, 1e-3, 1e3);
    const Eigen::Matrix<double, 3, 4> P = lambda * c.K * Rt;
    absl::StrAppend(&text, c.name, "\n");
    for (int r = 0; r < 3; ++r) {
      absl::StrAppendFormat(&text, "%.17g %.17g %.17g %.17g\n", P(r, 0), P(r, 1), P(r, 2), P(r, 3));
    }
    cameras.push_back(c);
  }
  WriteText(dir.File("p.txt"), text);
  ProjectionRigOptions options;
  options.width = 1000;
  options.height = 800;
  const auto rig = ReadProjectionRig(dir.File("p.txt"), options);
  ASSERT_TRUE(rig.ok()) << rig.status();
  ASSERT_EQ(rig->NumCameras(), 6);
  for (int i = 0; i < 6; ++i) {
    const Camera& got = rig->cameras[i];
    const Camera& want = cameras[i];
    SCOPED_TRACE(want.name);
    EXPECT_EQ(got.name, want.name);
    EXPECT_LT((got.K - want.K).cwiseAbs().maxCoeff(), 1e-8);
    const Rigid3d& got_t = got.cam_from_world;
    const Rigid3d& want_t = want.cam_from_world;
    EXPECT_LT((got_t.rotation - want_t.rotation).cwiseAbs().maxCoeff(), 1e-10);
    EXPECT_LT((got_t.translation - want_t.translation).cwiseAbs().maxCoeff(), 1e-10);
    EXPECT_NEAR(got_t.rotation.determinant(), 1.0, 1e-12);
  }
}

TEST(CameraProjectionRigTest, ReadsKRtBlocksAndAppliesUnitsAndUp) {
  std::mt19937_64 rng(42);
  // A ring in metres, expressed in a "file" frame with another up axis, decimetres and an offset.
  CameraRig ring = MakeRingRig(8, 2.5, 1.8, Eigen::Vector3d(0, 0, 1.0), 800, 600, 60.0);
  for (Camera& c : ring.cameras) {
    c.dist << Uniform(rng, -0.1, 0.1), Uniform(rng, -0.1, 0.1), 0, 0, 0;
  }
  Similarity3 file_from_world;
  file_from_world.scale = 10.0;
  file_from_world.rotation = RandomRotation(rng);
  file_from_world.translation = Eigen::Vector3d(3, -4, 20);
  const auto file_rig = TransformRig(ring, file_from_world);
  ASSERT_TRUE(file_rig.ok()) << file_rig.status();
  std::string text;
  for (const Camera& c : file_rig->cameras) text += KRtBlock(c, 2);
  TempDir dir;
  WriteText(dir.File("calib.txt"), absl::StrReplaceAll(text, {{"\n", "\r\n"}}));

  ProjectionRigOptions options;
  options.unit_scale = 0.1;
  options.up = file_from_world.rotation * Eigen::Vector3d::UnitZ() * 3.0;
  options.center_horizontally = true;
  options.width = 800;
  options.height = 600;
  Similarity3 world_from_file;
  const auto rig = ReadProjectionRig(dir.File("calib.txt"), options, &world_from_file);
  ASSERT_TRUE(rig.ok()) << rig.status();
  ASSERT_EQ(rig->NumCameras(), 8);
  EXPECT_EQ(rig->up, Eigen::Vector3d::UnitZ());
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Camera& c : rig->cameras) centroid += c.Center() / 8.0;
  EXPECT_NEAR(centroid.x(), 0.0, 1e-9);
  EXPECT_NEAR(centroid.y(), 0.0, 1e-9);
  for (const Camera& c : rig->cameras) {
    EXPECT_NEAR(c.Center().z(), rig->cameras[0].Center().z(), 1e-9);  // the ring is level
    EXPECT_NEAR((c.Center() - centroid).norm(), 2.5, 1e-9);           // and in metres
    EXPECT_EQ(c.dist[0], file_rig->cameras[&c - rig->cameras.data()].dist[0]);
  }
  // Pixels of file-frame points are unchanged by the mapping.
  for (int i = 0; i < 20; ++i) {
    const Camera& c = file_rig->cameras[i % 8];
    const Eigen::Vector3d x_file = PointInFront(rng, c);
    const Eigen::Vector2d before = c.Project(x_file);
    const Eigen::Vector2d after = rig->cameras[i % 8].Project(world_from_file.Apply(x_file));
    EXPECT_LT((before - after).norm(), 1e-6);
  }
}

TEST(CameraProjectionRigTest, RejectsBadBlocksAndOptions) {
  TempDir dir;
  WriteText(dir.File("bad.txt"), "cam0\n1 2 3\n4 5 6\n7 8 9\n1 2\n");
  ProjectionRigOptions options;
  options.width = 100;
  options.height = 100;
  auto rig = ReadProjectionRig(dir.File("bad.txt"), options);
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(std::string(rig.status().message()), HasSubstr("bad.txt:1: camera 'cam0'"));
  EXPECT_THAT(std::string(rig.status().message()), HasSubstr("got 11"));
  options.width = 0;
  rig = ReadProjectionRig(dir.File("bad.txt"), options);
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(std::string(rig.status().message()), HasSubstr("ProjectionRigOptions.width"));
}

TEST(CameraProjectionRigTest, TransformKeepsProjections) {
  std::mt19937_64 rng(43);
  const CameraRig rig = RandomRig(rng, 5);
  Similarity3 sim;
  sim.scale = 0.37;
  sim.rotation = RandomRotation(rng);
  sim.translation = Eigen::Vector3d(1.5, -2.0, 0.25);
  const auto moved = TransformRig(rig, sim);
  ASSERT_TRUE(moved.ok()) << moved.status();
  EXPECT_TRUE(moved->Validate().ok()) << moved->Validate();
  EXPECT_LT((moved->up - sim.rotation * rig.up).norm(), 1e-12);
  for (int i = 0; i < rig.NumCameras(); ++i) {
    const Camera& c = rig.cameras[i];
    EXPECT_LT((moved->cameras[i].Center() - sim.Apply(c.Center())).norm(), 1e-12);
    for (int j = 0; j < 50; ++j) {
      const Eigen::Vector3d x = PointInFront(rng, c);
      EXPECT_LT((moved->cameras[i].Project(sim.Apply(x)) - c.Project(x)).norm(), 1e-8);
      EXPECT_NEAR(moved->cameras[i].Depth(sim.Apply(x)), sim.scale * c.Depth(x), 1e-12);
    }
  }
  sim.scale = -1.0;
  EXPECT_FALSE(TransformRig(rig, sim).ok());
}

TEST(CameraProjectionRigTest, ThuWdCalibration) {
  const std::string path = SharedDir() + "/realdata/thu-wd/calibParamsI.txt";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "thu-wd data not found at " << path;
  ProjectionRigOptions options;
  options.unit_scale = 0.1;
  options.up = Eigen::Vector3d(-0.054, -0.916, -0.398);
  options.center_horizontally = true;
  options.width = 1024;
  options.height = 768;
  Similarity3 world_from_file;
  const auto rig = ReadProjectionRig(path, options, &world_from_file);
  ASSERT_TRUE(rig.ok()) << rig.status();
  ASSERT_EQ(rig->NumCameras(), 20);
  EXPECT_EQ(rig->cameras[0].name, "0");
  EXPECT_EQ(rig->cameras[19].name, "19");
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Camera& c : rig->cameras) {
    EXPECT_GE(c.K(0, 0), 893.0);
    EXPECT_LE(c.K(0, 0), 903.0);
    EXPECT_NE(c.K(0, 1), 0.0);  // the file's skew is kept
    EXPECT_NE(c.dist[0], 0.0);
    centroid += c.Center() / 20.0;
  }
  double max_off_plane = 0.0, min_radius = 1e9, max_radius = 0.0;
  for (const Camera& c : rig->cameras) {
    max_off_plane = std::max(max_off_plane, std::abs(c.Center().z() - centroid.z()));
    const double radius = (c.Center() - centroid).norm();
    min_radius = std::min(min_radius, radius);
    max_radius = std::max(max_radius, radius);
  }
  EXPECT_LT(max_off_plane, 0.2);
  EXPECT_GT(min_radius, 2.0);
  EXPECT_LT(max_radius, 2.45);
  EXPECT_NEAR(centroid.x(), 0.0, 1e-9);
  EXPECT_NEAR(centroid.y(), 0.0, 1e-9);
  // The subject (visual-hull centre, file units) sits below the ring, near its axis, and is seen
  // by every camera — inside its silhouette where the masks are there.
  const Eigen::Vector3d subject = world_from_file.Apply(Eigen::Vector3d(0.06, 0.9, 23.7));
  EXPECT_GT(centroid.z() - subject.z(), 0.5);
  EXPECT_LT(centroid.z() - subject.z(), 1.5);
  EXPECT_LT(subject.head<2>().norm(), 0.3);
  EXPECT_TRUE(rig->CheckInFront({subject}).ok());
  int in_silhouette = 0, masks = 0;
  for (const Camera& c : rig->cameras) {
    const Eigen::Vector2d uv = c.Project(subject);
    EXPECT_GE(uv.x(), 0.0) << c.name;
    EXPECT_LT(uv.x(), c.width - 1.0) << c.name;
    EXPECT_GE(uv.y(), 0.0) << c.name;
    EXPECT_LT(uv.y(), c.height - 1.0) << c.name;
    const std::string mask_path = absl::StrCat(SharedDir(), "/realdata/thu-wd/silhouettes/WD2_",
                                               c.name, "_00020_segmented.png");
    const cv::Mat mask = cv::imread(mask_path, cv::IMREAD_GRAYSCALE);
    if (mask.empty()) continue;
    ++masks;
    in_silhouette += mask.at<unsigned char>(static_cast<int>(std::lround(uv.y())),
                                            static_cast<int>(std::lround(uv.x()))) > 127;
  }
  EXPECT_EQ(in_silhouette, masks);
}

// ---------------------------------------------------------------------------------------------

TEST(CameraValidateTest, EachProblemHasItsOwnMessage) {
  std::mt19937_64 rng(51);
  const CameraRig good = RandomRig(rng, 4);
  ASSERT_TRUE(good.Validate().ok()) << good.Validate();
  struct Case {
    std::function<void(CameraRig*)> edit;
    std::string expected;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<Case> cases = {
      {[](CameraRig* r) { r->cameras[3].K(0, 0) = -5; },
       "camera 'cam03': K: fx must be > 0 (got -5)"},
      {[](CameraRig* r) { r->cameras[1].K(1, 1) = 0; },
       "camera 'cam01': K: fy must be > 0 (got 0)"},
      {[&](CameraRig* r) { r->cameras[2].cam_from_world.translation.y() = nan; },
       "camera 'cam02': t: has non-finite"},
      {[&](CameraRig* r) { r->cameras[2].dist[1] = nan; }, "camera 'cam02': dist: has non-finite"},
      {[](CameraRig* r) { r->cameras[0].cam_from_world.rotation.row(0) *= -1; },
       "camera 'cam00': R: not a proper rotation"},
      {[](CameraRig* r) { r->cameras[0].cam_from_world.rotation(0, 0) += 1e-3; },
       "camera 'cam00': R: not a proper rotation"},
      {[](CameraRig* r) { r->cameras[1].width = 0; },
       "camera 'cam01': width: image size must be > 0"},
      {[](CameraRig* r) { r->cameras[1].height = -2; },
       "camera 'cam01': height: image size must be > 0"},
      {[](CameraRig* r) { r->cameras[2].name = "cam00"; },
       "camera 'cam00': name: duplicates camera 0"},
      {[](CameraRig* r) { r->cameras[2].name = ""; }, "camera 2: name: is empty"},
      {[](CameraRig* r) { r->cameras[2].name = "../../etc/x"; },
       "camera '../../etc/x': name: must be 1 to 64 letters, digits"},
      {[](CameraRig* r) { r->cameras[2].name = "a/b"; }, "camera 'a/b': name: must be 1 to 64"},
      {[](CameraRig* r) { r->cameras[2].name = std::string(65, 'c'); }, "name: must be 1 to 64"},
      {[](CameraRig* r) { r->cameras[3].K(0, 2) = -10; },
       "camera 'cam03': K: principal point (-10, "},
      {[](CameraRig* r) { r->cameras[3].K(2, 2) = 2; }, "camera 'cam03': K: must be [fx s cx"},
      {[](CameraRig* r) { r->up *= 2; }, "rig: up: must be a finite unit vector"},
      {[](CameraRig* r) { r->cameras.clear(); }, "rig: has no cameras"},
  };
  for (const Case& c : cases) {
    CameraRig rig = good;
    c.edit(&rig);
    const absl::Status s = rig.Validate();
    ASSERT_FALSE(s.ok()) << c.expected;
    EXPECT_THAT(std::string(s.message()), HasSubstr(c.expected));
  }
}

TEST(CameraValidateTest, CheckInFrontNamesTheCamera) {
  const CameraRig rig = MakeRingRig(6, 3.0, 1.5, Eigen::Vector3d(0, 0, 1), 640, 480, 50.0);
  std::vector<Eigen::Vector3d> volume;
  for (int i = 0; i < 8; ++i) {
    volume.emplace_back(i & 1 ? 0.4 : -0.4, i & 2 ? 0.4 : -0.4, i & 4 ? 2.0 : 0.0);
  }
  EXPECT_TRUE(rig.CheckInFront(volume).ok()) << rig.CheckInFront(volume);
  volume.emplace_back(3.5, 0.0, 1.5);  // behind cam00 (at azimuth 0, radius 3)
  const absl::Status s = rig.CheckInFront(volume);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(std::string(s.message()), HasSubstr("camera 'cam00': point 8"));
}

TEST(CameraRingRigTest, SeesTargetAtCentreWithUpUp) {
  const Eigen::Vector3d target(0.3, -0.2, 0.9);
  const CameraRig rig = MakeRingRig(12, 3.0, 1.6, target, 640, 480, 60.0);
  ASSERT_EQ(rig.NumCameras(), 12);
  ASSERT_TRUE(rig.Validate().ok()) << rig.Validate();
  EXPECT_EQ(rig.cameras[0].name, "cam00");
  EXPECT_EQ(rig.cameras[11].name, "cam11");
  for (const Camera& c : rig.cameras) {
    SCOPED_TRACE(c.name);
    const Eigen::Vector2d centre = c.Project(target);
    EXPECT_NEAR(centre.x(), 319.5, 1e-9);
    EXPECT_NEAR(centre.y(), 239.5, 1e-9);
    EXPECT_NEAR(c.Center().z(), 1.6, 1e-12);
    EXPECT_NEAR((c.Center() - target).head<2>().norm(), 3.0, 1e-12);
    const Eigen::Vector2d above = c.Project(target + 0.3 * Eigen::Vector3d::UnitZ());
    EXPECT_LT(above.y(), centre.y() - 10.0);
    EXPECT_NEAR(above.x(), centre.x(), 1e-6);  // no roll
    // The horizontal field of view spans the image width.
    const Eigen::Vector3d forward = c.cam_from_world.rotation.row(2).transpose();
    const Eigen::Vector3d right = c.cam_from_world.rotation.row(0).transpose();
    const Eigen::Vector3d edge = c.Center() + forward + std::tan(M_PI / 6) * right;
    EXPECT_NEAR(c.Project(edge).x(), 639.5, 1e-6);  // the outer edge of the last pixel
  }
}

}  // namespace
}  // namespace scape
