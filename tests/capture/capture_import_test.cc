#include "core/capture/capture_import.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/body/rotation.h"
#include "core/camera/rig_io.h"
#include "core/camera/rig_transforms.h"
#include "core/capture/capture.h"
#include "tests/testing/test_util.h"

namespace scape {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::TempDir;

// The studio: 8 cameras on a level ring of 3 m radius, 2.2 m high, looking at (0, 0, 1) (metres,
// +Z up), 160 × 120 pixels.
CameraRig Studio() { return MakeRingRig(8, 3.0, 2.2, Eigen::Vector3d(0, 0, 1.0), 160, 120, 70.0); }

// The subject of frame f: a box 0.4 × 0.3 × 1.7 m standing on the floor, walking along +x from
// (0.3, −0.2).
Eigen::Vector3d SubjectFoot(int f) { return Eigen::Vector3d(0.3 + 0.05 * f, -0.2, 0.0); }

// The box's silhouette in `camera` (the convex hull of its projected corners), 255 = inside.
cv::Mat BoxMask(const Camera& camera, int f) {
  std::vector<cv::Point> corners;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d x =
        SubjectFoot(f) +
        Eigen::Vector3d((i & 1 ? 0.2 : -0.2), (i & 2 ? 0.15 : -0.15), (i & 4 ? 1.7 : 0.0));
    const Eigen::Vector2d uv = camera.Project(x);
    corners.emplace_back(static_cast<int>(std::lround(uv.x())),
                         static_cast<int>(std::lround(uv.y())));
  }
  std::vector<cv::Point> hull;
  cv::convexHull(corners, hull);
  cv::Mat m = cv::Mat::zeros(camera.height, camera.width, CV_8UC1);
  cv::fillConvexPoly(m, hull, cv::Scalar(255));
  return m;
}

// The studio in a file frame: decimetres, up along a tilted axis, shifted.
Similarity3 FileFromWorld() {
  Similarity3 s;
  s.scale = 10.0;
  s.rotation = AxisRotation(0, 1.9) * AxisRotation(2, 0.4);
  s.translation = Eigen::Vector3d(3, -4, 20);
  return s;
}

// One-line cameras: "name P(12)" for even cameras and "name K R t" (21) for odd ones.
std::string OneLineCalibration(const CameraRig& rig) {
  std::string text = "# name, then P or K R t\n";
  for (const Camera& c : rig.cameras) {
    absl::StrAppend(&text, c.name);
    if ((&c - rig.cameras.data()) % 2 == 0) {
      Eigen::Matrix<double, 3, 4> Rt;
      Rt << c.cam_from_world.rotation, c.cam_from_world.translation;
      const Eigen::Matrix<double, 3, 4> P = 2.5 * c.K * Rt;
      for (int i = 0; i < 12; ++i)
        absl::StrAppend(&text, absl::StrFormat(" %.17g", P(i / 4, i % 4)));
    } else {
      for (int i = 0; i < 9; ++i)
        absl::StrAppend(&text, absl::StrFormat(" %.17g", c.K(i / 3, i % 3)));
      for (int i = 0; i < 9; ++i)
        absl::StrAppend(&text, absl::StrFormat(" %.17g", c.cam_from_world.rotation(i / 3, i % 3)));
      for (int i = 0; i < 3; ++i)
        absl::StrAppend(&text, absl::StrFormat(" %.17g", c.cam_from_world.translation[i]));
    }
    text += "\n";
  }
  return text;
}

void WriteFile(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path) << text;
}

void WriteImage(const std::string& path, const cv::Mat& image) {
  fs::create_directories(fs::path(path).parent_path());
  ASSERT_TRUE(cv::imwrite(path, image)) << path;
}

double Iou(const cv::Mat& a, const cv::Mat& b) {
  const double inter = cv::countNonZero(a & b), uni = cv::countNonZero(a | b);
  return uni == 0 ? 1.0 : inter / uni;
}

// A text calibration of the studio in the file frame, masks for frames 10, 12, 14 as
// <dir>/seq/cam<NN>/f<frame:04d>.png.
struct TextSequence {
  TempDir dir;
  CameraRig world = Studio();
  std::string calibration = dir.File("calib.txt");
  std::string masks = dir.File("seq/{camera}/f{frame:04d}.png");
  TextSequence() {
    const auto file_rig = TransformRig(world, FileFromWorld());
    EXPECT_TRUE(file_rig.ok());
    WriteFile(calibration, OneLineCalibration(*file_rig));
    for (int f : {10, 12, 14})
      for (const Camera& c : world.cameras)
        WriteImage(dir.File(absl::StrFormat("seq/%s/f%04d.png", c.name, f)), BoxMask(c, f - 10));
  }
};

TEST(CaptureImport, TextSequenceFindsUpUnitsAndFloor) {
  TextSequence s;
  CaptureImportOptions o;
  o.calibration = s.calibration;
  o.masks = s.masks;
  o.out = s.dir.File("capture");
  const auto summary = ImportCapture(o);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ((*summary)["format"], "text");
  EXPECT_EQ((*summary)["frames"]["count"], 3);
  EXPECT_EQ((*summary)["frames"]["first"], 10);
  EXPECT_EQ((*summary)["masks"], 24);
  EXPECT_EQ((*summary)["width"], 160);  // from the pictures
  const auto& world = (*summary)["world"];
  EXPECT_EQ(world["up_method"], "camera ring");
  EXPECT_EQ(world["unit_scale"], 0.1);
  // The hull is taller than the box (rays from above meet over its top).
  EXPECT_GT(world["subject_height_m"].get<double>(), 1.65);
  EXPECT_LT(world["subject_height_m"].get<double>(), 2.0);
  EXPECT_EQ(world["origin"], "floor under the subject");

  const auto capture = ReadCapture(o.out, /*load_masks=*/true);
  ASSERT_TRUE(capture.ok()) << capture.status();
  ASSERT_EQ(capture->frames.size(), 3u);
  EXPECT_EQ(capture->frames[1].frame, 12);  // the source's numbers
  // The imported world is the studio's up to a turn about the vertical (the heading, which no
  // data tells), moved so that the first frame's subject stands at the origin: each camera as
  // high above the floor and as far from the subject as in the studio (within a few centimetres),
  // its rotation the studio's but for that turn (within half a degree).
  for (int i = 0; i < s.world.NumCameras(); ++i) {
    const Camera& truth = s.world.cameras[i];
    const Camera& got = capture->rig.cameras[i];
    ASSERT_EQ(got.name, truth.name);
    const Eigen::Vector3d expected = truth.Center() - SubjectFoot(0);
    EXPECT_NEAR(got.Center().z(), expected.z(), 0.04) << got.name;
    EXPECT_NEAR(got.Center().head<2>().norm(), expected.head<2>().norm(), 0.04) << got.name;
    const Eigen::Matrix3d turn =
        got.cam_from_world.rotation.transpose() * truth.cam_from_world.rotation;
    EXPECT_GT((turn * Eigen::Vector3d::UnitZ()).z(), std::cos(0.5 * M_PI / 180)) << got.name;
    EXPECT_LT((got.K - truth.K).norm(), 1e-6);
  }
  EXPECT_GT(Iou(capture->frames[2].masks[3], BoxMask(s.world.cameras[3], 4)), 0.999);
  EXPECT_TRUE(fs::exists(o.out + "/import.json"));
  EXPECT_FALSE(fs::exists(o.out + ".importing"));
}

TEST(CaptureImport, FlagsOverrideTheWorldFrameAndRangeAndStepSelectFrames) {
  TextSequence s;
  CaptureImportOptions o;
  o.calibration = s.calibration;
  o.masks = s.masks;
  o.out = s.dir.File("capture");
  o.first = 12;
  o.step = 2;
  o.scale = 0.5;
  o.up = FileFromWorld().rotation * Eigen::Vector3d::UnitZ();
  o.unit_scale = 0.1;
  o.origin = CaptureImportOptions::Origin::kFile;
  const auto summary = ImportCapture(o);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ((*summary)["frames"]["count"], 2);
  EXPECT_EQ((*summary)["frames"]["first"], 12);
  EXPECT_EQ((*summary)["width"], 80);
  EXPECT_EQ((*summary)["world"]["up_method"], "flag");
  const auto capture = ReadCapture(o.out);
  ASSERT_TRUE(capture.ok()) << capture.status();
  // Up and units given, the origin the file's: centres are the studio's rotated about the vertical
  // by the file frame's remaining turn, at the same height above the file origin's.
  for (int i = 0; i < s.world.NumCameras(); ++i) {
    const Eigen::Vector3d truth = s.world.cameras[i].Center() - s.world.cameras[0].Center();
    const Eigen::Vector3d got = capture->rig.cameras[i].Center() - capture->rig.cameras[0].Center();
    EXPECT_NEAR(got.z(), truth.z(), 1e-9);
    EXPECT_NEAR(got.norm(), truth.norm(), 1e-9);
  }
}

TEST(CaptureImport, EasyMocapFolderWithJpgMasksKeepsTheCalibrationsWorld) {
  TempDir dir;
  const CameraRig world = Studio();
  const std::string root = dir.File("easymocap");
  fs::create_directories(root);
  ASSERT_TRUE(WriteOpenCvRig(world, root + "/intri.yml", root + "/extri.yml").ok());
  {  // EasyMocap writes no `up`: drop the project's extension.
    cv::FileStorage in(root + "/extri.yml", cv::FileStorage::READ);
    cv::FileStorage out(root + "/extri2.yml", cv::FileStorage::WRITE);
    std::vector<std::string> names;
    in["names"] >> names;
    out << "names" << names;
    for (const std::string& n : names) {
      cv::Mat r, rot, t;
      in["R_" + n] >> r;
      in["Rot_" + n] >> rot;
      in["T_" + n] >> t;
      out << "R_" + n << r << "Rot_" + n << rot << "T_" + n << t;
    }
  }
  fs::rename(root + "/extri2.yml", root + "/extri.yml");
  for (int f = 0; f < 2; ++f)
    for (const Camera& c : world.cameras)
      WriteImage(absl::StrFormat("%s/mask/%s/%06d.jpg", root, c.name, f), BoxMask(c, f));
  CaptureImportOptions o;
  o.easymocap = root;
  o.out = dir.File("capture");
  const auto summary = ImportCapture(o);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ((*summary)["format"], "opencv");
  EXPECT_EQ((*summary)["frames"]["count"], 2);
  // No `up` in extri.yml: found from the cameras, and snapped to the file's +Z.
  EXPECT_EQ((*summary)["world"]["up_snapped_to"], "+Z");
  EXPECT_EQ((*summary)["world"]["origin"], "file");
  const auto capture = ReadCapture(o.out, true);
  ASSERT_TRUE(capture.ok()) << capture.status();
  for (int i = 0; i < world.NumCameras(); ++i)
    EXPECT_LT((capture->rig.cameras[i].Center() - world.cameras[i].Center()).norm(), 1e-9);
  // JPEG's ringing is thresholded away.
  EXPECT_GT(Iou(capture->frames[1].masks[5], BoxMask(world.cameras[5], 1)), 0.98);
}

TEST(CaptureImport, Pose2SimCalibrationWithPgmAndPbmMasks) {
  TempDir dir;
  const CameraRig world = Studio();
  std::string toml;
  for (const Camera& c : world.cameras) {
    cv::Mat rvec;
    cv::Mat R(3, 3, CV_64F);
    for (int i = 0; i < 9; ++i)
      R.at<double>(i / 3, i % 3) = c.cam_from_world.rotation(i / 3, i % 3);
    cv::Rodrigues(R, rvec);
    const Eigen::Vector3d& t = c.cam_from_world.translation;
    absl::StrAppend(
        &toml,
        absl::StrFormat(
            "[%s]\nname = \"%s\"\nsize = [ %d.0, %d.0,]\nmatrix = [ [ %.17g, 0.0, %.17g,], [ 0.0, "
            "%.17g, %.17g,], [ 0.0, 0.0, 1.0,],]\ndistortions = [ 0.0, 0.0, 0.0, 0.0,]\nrotation = "
            "[ "
            "%.17g, %.17g, %.17g,]\ntranslation = [ %.17g, %.17g, %.17g,]\nfisheye = false\n\n",
            c.name, c.name, c.width, c.height, c.K(0, 0), c.K(0, 2), c.K(1, 1), c.K(1, 2),
            rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2), t.x(), t.y(), t.z()));
  }
  toml += "[metadata]\nadjusted = false\nerror = 0.0\n";
  WriteFile(dir.File("Calib.toml"), toml);
  const auto rig = ReadPose2SimRig(dir.File("Calib.toml"));
  ASSERT_TRUE(rig.ok()) << rig.status();
  ASSERT_EQ(rig->NumCameras(), 8);
  for (int i = 0; i < 8; ++i) {
    EXPECT_LT(
        (rig->cameras[i].cam_from_world.rotation - world.cameras[i].cam_from_world.rotation).norm(),
        1e-9);
    EXPECT_LT((rig->cameras[i].Center() - world.cameras[i].Center()).norm(), 1e-9);
  }
  // Half the cameras' masks as PGM, half as PBM (as OpenCV writes them: foreground white).
  for (const Camera& c : world.cameras)
    WriteImage(dir.File(c.name + ((&c - world.cameras.data()) % 2 ? ".pbm" : ".pgm")),
               BoxMask(c, 0));
  for (const Camera& c : world.cameras)
    if ((&c - world.cameras.data()) % 2)
      fs::rename(dir.File(c.name + ".pbm"), dir.File(c.name + ".pgm"));  // one pattern: .pgm
  CaptureImportOptions o;
  o.calibration = dir.File("Calib.toml");
  o.masks = dir.File("{camera}.pgm");
  o.frame = 7;
  o.out = dir.File("capture");
  const auto summary = ImportCapture(o);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ((*summary)["format"], "pose2sim");
  const auto capture = ReadCapture(o.out, true);
  ASSERT_TRUE(capture.ok()) << capture.status();
  ASSERT_EQ(capture->frames.size(), 1u);
  EXPECT_EQ(capture->frames[0].frame, 7);
  for (int i = 0; i < 8; ++i)
    EXPECT_GT(Iou(capture->frames[0].masks[i], BoxMask(world.cameras[i], 0)), 0.999) << i;

  WriteFile(dir.File("bad.toml"), "[cam_01]\nname = \"a\"\nsize = [ 1, 2, 3 ]\n");
  const auto bad = ReadPose2SimRig(dir.File("bad.toml"));
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.status().message(), HasSubstr("[cam_01]: size: expected 2 numbers"));
  WriteFile(dir.File("syntax.toml"), "[cam_01\n");
  EXPECT_THAT(ReadPose2SimRig(dir.File("syntax.toml")).status().message(), HasSubstr(":1:"));
}

// A textured background plate of camera i, and the picture of frame f: the plate with the box
// painted in a flat colour.
cv::Mat Plate(int i, int width, int height) {
  cv::Mat plate(height, width, CV_8UC3);
  cv::RNG rng(100 + i);
  rng.fill(plate, cv::RNG::UNIFORM, cv::Scalar(40, 40, 40), cv::Scalar(120, 120, 120));
  cv::GaussianBlur(plate, plate, cv::Size(5, 5), 0);
  return plate;
}
cv::Mat Picture(const cv::Mat& plate, const cv::Mat& mask) {
  cv::Mat picture = plate.clone();
  picture.setTo(cv::Scalar(30, 200, 230), mask);
  return picture;
}

TEST(CaptureImport, ColourImagesAndVideosAgainstBackgroundPlates) {
  TempDir dir;
  const CameraRig world = Studio();
  ASSERT_TRUE(WriteRigJson(world, dir.File("rig.json")).ok());
  for (const Camera& c : world.cameras) {
    const int i = static_cast<int>(&c - world.cameras.data());
    const cv::Mat plate = Plate(i, c.width, c.height);
    WriteImage(dir.File("bg/" + c.name + ".png"), plate);
    for (int f = 0; f < 3; ++f)
      WriteImage(dir.File(absl::StrFormat("img/%06d/%s.png", f, c.name)),
                 Picture(plate, BoxMask(c, f)));
    fs::create_directories(dir.File("video"));
    cv::VideoWriter video(dir.File("video/" + c.name + ".avi"), cv::CAP_OPENCV_MJPEG,
                          cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25,
                          cv::Size(c.width, c.height));
    ASSERT_TRUE(video.isOpened());
    video.set(cv::VIDEOWRITER_PROP_QUALITY, 100);
    for (int f = 0; f < 4; ++f) video.write(Picture(plate, BoxMask(c, f)));
  }
  CaptureImportOptions o;
  o.calibration = dir.File("rig.json");
  o.images = dir.File("img/{frame}/{camera}.png");
  o.backgrounds = dir.File("bg/{camera}.png");
  o.out = dir.File("from_images");
  const auto images = ImportCapture(o);
  ASSERT_TRUE(images.ok()) << images.status();
  EXPECT_EQ((*images)["frames"]["count"], 3);
  auto capture = ReadCapture(o.out, true);
  ASSERT_TRUE(capture.ok()) << capture.status();
  for (int i = 0; i < 8; ++i)
    EXPECT_GT(Iou(capture->frames[2].masks[i], BoxMask(world.cameras[i], 2)), 0.97) << i;

  o.images.clear();
  o.videos = dir.File("video/{camera}.avi");
  o.first = 1;
  o.out = dir.File("from_videos");
  const auto videos = ImportCapture(o);
  ASSERT_TRUE(videos.ok()) << videos.status();
  EXPECT_EQ((*videos)["frames"]["count"], 3);
  EXPECT_EQ((*videos)["frames"]["first"], 1);
  capture = ReadCapture(o.out, true);
  ASSERT_TRUE(capture.ok()) << capture.status();
  ASSERT_EQ(capture->frames.size(), 3u);
  EXPECT_EQ(capture->frames.back().frame, 3);
  for (int i = 0; i < 8; ++i)
    // MJPEG's halved chroma blurs the box's edges by a pixel or two.
    EXPECT_GT(Iou(capture->frames.back().masks[i], BoxMask(world.cameras[i], 3)), 0.85) << i;
}

TEST(CaptureImport, ErrorsNameTheCameraAndFrameAndLeaveNothingBehind) {
  TextSequence s;
  CaptureImportOptions o;
  o.calibration = s.calibration;
  o.masks = s.masks;
  o.out = s.dir.File("capture");
  // A frame missing for one camera.
  fs::remove(s.dir.File("seq/cam03/f0012.png"));
  auto r = ImportCapture(o);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("camera 'cam03', frame 12: no picture"));
  EXPECT_FALSE(fs::exists(o.out));
  EXPECT_FALSE(fs::exists(o.out + ".importing"));
  // ... imported as a dropped view when allowed.
  o.allow_missing = true;
  r = ImportCapture(o);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ((*r)["dropped_views"].size(), 1u);
  EXPECT_EQ((*r)["dropped_views"][0]["camera"], "cam03");
  const auto capture = ReadCapture(o.out);
  ASSERT_TRUE(capture.ok());
  EXPECT_EQ(capture->frames[1].dropped_views, std::vector<std::string>{"cam03"});
  // The folder exists now: not replaced without --overwrite.
  r = ImportCapture(o);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("--overwrite"));
  o.overwrite = true;
  o.out = s.dir.File("capture2");
  // A picture of the wrong size names its camera, frame and file; nothing is left.
  WriteImage(s.dir.File("seq/cam05/f0014.png"), cv::Mat::zeros(100, 100, CV_8UC1));
  r = ImportCapture(o);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("camera 'cam05', frame 14"));
  EXPECT_THAT(r.status().message(), HasSubstr("100x100, but the camera is calibrated for 160x120"));
  EXPECT_FALSE(fs::exists(o.out));
  EXPECT_FALSE(fs::exists(o.out + ".importing"));
  // A camera of the calibration without any picture.
  fs::remove_all(s.dir.File("seq/cam07"));
  r = ImportCapture(o);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("camera 'cam07' of the calibration has no masks"));
  // Bad patterns.
  o.masks = s.dir.File("seq/cam00/f{frame}.png");
  EXPECT_THAT(ImportCapture(o).status().message(), HasSubstr("needs {camera}"));
  o.masks = s.dir.File("seq/{camera}/{index}.png");
  EXPECT_THAT(ImportCapture(o).status().message(), HasSubstr("unknown placeholder {index}"));
  // Masks that do not intersect in 3D: a calibration that is not theirs.
  o.masks = s.dir.File("corner/{camera}.png");
  for (const Camera& c : s.world.cameras) {
    cv::Mat corner = cv::Mat::zeros(120, 160, CV_8UC1);
    corner(cv::Rect(2, 2, 8, 8)).setTo(255);
    WriteImage(s.dir.File("corner/" + c.name + ".png"), corner);
  }
  r = ImportCapture(o);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("the visual hull is empty"));
}

TEST(CaptureImport, EstimateUpFallsBackToImageUpOffARing) {
  // Three cameras in a row on one wall, level and looking down at the subject: no ring, and
  // their mean image-up leans towards the subject, but their image x-axes are all horizontal.
  CameraRig wall;
  for (int i = 0; i < 3; ++i)
    wall.cameras.push_back(
        LookAtCamera(Eigen::Vector3d(-1 + i, -3, 1.5), Eigen::Vector3d(0, 0, 1), 160, 120, 150));
  const auto e = EstimateUp(wall, 0.0);
  ASSERT_TRUE(e.ok()) << e.status();
  EXPECT_EQ(e->method, "image up");
  EXPECT_GT(e->up.z(), std::cos(0.2 * M_PI / 180));
  const auto ring = EstimateUp(Studio());
  ASSERT_TRUE(ring.ok());
  EXPECT_EQ(ring->method, "camera ring");
  EXPECT_EQ(ring->snapped_to, "+Z");
}

TEST(CaptureImport, ThuWdSequenceImportFindsTheHandMeasuredFrame) {
  const std::string root = testing::SharedDir() + "/realdata/thu-wd";
  if (!fs::exists(root + "/calibParamsI.txt")) GTEST_SKIP() << "thu-wd data not found at " << root;
  TempDir dir;
  CaptureImportOptions o;
  o.calibration = root + "/calibParamsI.txt";
  o.masks = root + "/silhouettes/WD2_{camera}_{frame:05d}_segmented.png";
  o.scale = 0.25;
  o.out = dir.File("thu");
  const auto summary = ImportCapture(o);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ((*summary)["cameras"], 20);
  EXPECT_EQ((*summary)["frames"]["first"], 20);
  const auto& world = (*summary)["world"];
  EXPECT_EQ(world["unit_scale"], 0.1);  // decimetres
  const Eigen::Vector3d up(world["up_in_file"][0], world["up_in_file"][1], world["up_in_file"][2]);
  // The up direction found by hand for this capture.
  EXPECT_GT(up.dot(Eigen::Vector3d(-0.054, -0.916, -0.398).normalized()),
            std::cos(0.5 * M_PI / 180));
  EXPECT_GT(world["subject_height_m"].get<double>(), 1.5);
  EXPECT_LT(world["subject_height_m"].get<double>(), 1.9);
}

}  // namespace
}  // namespace scape
