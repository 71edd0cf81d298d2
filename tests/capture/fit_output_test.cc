#include "core/capture/fit_output.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/capture/fit_report.h"
#include "core/capture/gltf_export.h"
#include "tests/testing/test_util.h"

namespace scape {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::TempDir;

std::string Read(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// A tetrahedron moved and stretched frame by frame (world, metres, +Z up).
TriMesh Body(int k) {
  TriMesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, 0, 0.3, 0, 0, 0, 0.2, 0, 0, 0, 1.7 + 0.01 * k;
  m.vertices.col(0).array() += 0.1 * k;
  m.faces.resize(4, 3);
  m.faces << 0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2;
  return m;
}

// Three fitted frames (10, 11, 12), frame 11 the worst, with measurements and overlays.
absl::StatusOr<nlohmann::json> WriteThreeFrames(const std::string& folder, bool report) {
  FitOutputOptions o;
  o.folder = folder;
  o.overlays = true;
  o.report = report;
  o.fps = 25;
  auto writer = FitOutputWriter::Create(o);
  if (!writer.ok()) return writer.status();
  for (int k = 0; k < 3; ++k) {
    FrameFitResult f;
    f.frame = 10 + k;
    f.timestamp_s = k / 25.0;
    f.views = {"cam00", "cam01"};
    f.per_view.resize(2);
    f.precision = k == 1 ? 0.6 : 0.95;
    f.recall = k == 1 ? 0.7 : 0.96;
    f.cost = 1.0 + k;
    f.seconds = 0.5;
    f.measurements = {{"height", 1.70 + 0.01 * k}, {"waist_girth", 0.80}};
    cv::Mat observed = cv::Mat::zeros(60, 80, CV_8UC1), fitted = observed.clone();
    cv::rectangle(observed, cv::Rect(30, 10, 20, 45), cv::Scalar(255), cv::FILLED);
    cv::rectangle(fitted, cv::Rect(32 + 3 * k, 12, 20, 45), cv::Scalar(255), cv::FILLED);
    const TriMesh mesh = Body(k);
    if (auto s = (*writer)->Add(
            f, &mesh, {{"cam00", fitted, observed}, {"cam01", fitted, observed}}, std::nullopt);
        !s.ok())
      return s;
  }
  return (*writer)->Finish(nullptr, {});
}

TEST(FitOutput, AnimatedGlbHoldsEveryFramesMeshInYUp) {
  TempDir dir;
  ASSERT_TRUE(WriteThreeFrames(dir.File("fit"), false).ok());
  Faces faces;
  std::vector<Vertices> frames;
  std::vector<double> times;
  const absl::Status s = ReadAnimatedGlb(dir.File("fit/motion.glb"), &faces, &frames, &times);
  ASSERT_TRUE(s.ok()) << s;
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(faces, Body(0).faces);
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT((frames[k] - Body(k).vertices).cwiseAbs().maxCoeff(), 1e-6) << k;
    EXPECT_NEAR(times[k], k / 25.0, 1e-6);
  }
  // glTF's +Y is the world's up: the file's raw positions have the apex at y = 1.7.
  const std::string bytes = Read(dir.File("fit/motion.glb"));
  EXPECT_EQ(bytes.substr(0, 4), "glTF");
  EXPECT_THAT(bytes, HasSubstr("\"STEP\""));
  EXPECT_THAT(bytes, HasSubstr("\"weights\""));
  EXPECT_FALSE(fs::exists(dir.File("fit/motion.glb.tmp")));
}

TEST(FitOutput, MeasurementsCsvHasAFrameARow) {
  TempDir dir;
  ASSERT_TRUE(WriteThreeFrames(dir.File("fit"), false).ok());
  EXPECT_EQ(Read(dir.File("fit/measurements.csv")),
            "frame,timestamp_s,height,waist_girth\n"
            "10,0.000000,1.700000,0.800000\n"
            "11,0.040000,1.710000,0.800000\n"
            "12,0.080000,1.720000,0.800000\n");
}

TEST(FitOutput, ReportPutsTheWorstFramesFirst) {
  TempDir dir;
  const auto summary = WriteThreeFrames(dir.File("fit"), true);
  ASSERT_TRUE(summary.ok()) << summary.status();
  const std::string html = Read(dir.File("fit/report.html"));
  for (const char* id : {"chart-precision", "chart-recall", "chart-cost", "chart-seconds"})
    EXPECT_THAT(html, HasSubstr(absl::StrCat("id=\"", id, "\""))) << id;
  EXPECT_THAT(html, HasSubstr("<td>height</td><td class=\"n\">1.71</td>"));  // the mean
  const size_t worst = html.find("<b>frame 11</b>"), other = html.find("<b>frame 10</b>");
  ASSERT_NE(worst, std::string::npos);
  ASSERT_NE(other, std::string::npos);
  EXPECT_LT(worst, other);
  EXPECT_THAT(html, HasSubstr("src=\"data:image/png;base64,"));
  EXPECT_EQ(html.find("src=\"http"), std::string::npos);  // self-contained
}

// The page in a real browser: headless Chromium loads it, runs its script (no script errors), and
// the screenshot shows the charts' lines.
TEST(FitOutput, ReportOpensInHeadlessChromium) {
  const char* chromium = "/usr/bin/chromium";
  if (!fs::exists(chromium))
    GTEST_SKIP() << "no " << chromium << " (Debian's chromium package): the browser check needs it";
  TempDir dir;
  ASSERT_TRUE(WriteThreeFrames(dir.File("fit"), true).ok());
  const std::string page = "file://" + dir.File("fit/report.html");
  const std::string flags =
      "--headless --no-sandbox --disable-gpu --disable-dev-shm-usage --hide-scrollbars "
      "--enable-logging=stderr --v=0 --user-data-dir=" +
      dir.File("profile");
  const std::string dom_cmd = absl::StrCat(chromium, " ", flags, " --dump-dom ", page, " > ",
                                           dir.File("dom.html"), " 2> ", dir.File("dom.log"));
  ASSERT_EQ(std::system(dom_cmd.c_str()), 0) << Read(dir.File("dom.log"));
  const std::string dom = Read(dir.File("dom.html"));
  // The script ran to its end and counted the four charts.
  EXPECT_THAT(dom, HasSubstr("data-loaded=\"4\""));
  const std::string log = Read(dir.File("dom.log"));
  EXPECT_EQ(log.find("Uncaught"), std::string::npos) << log;
  const std::string shot_cmd = absl::StrCat(
      chromium, " ", flags, " --window-size=1280,1400 --screenshot=", dir.File("shot.png"), " ",
      page, " > /dev/null 2> ", dir.File("shot.log"));
  ASSERT_EQ(std::system(shot_cmd.c_str()), 0) << Read(dir.File("shot.log"));
  const cv::Mat shot = cv::imread(dir.File("shot.png"), cv::IMREAD_COLOR);
  ASSERT_FALSE(shot.empty());
  EXPECT_EQ(shot.cols, 1280);
  // The precision chart's line (#1f77b4) and the overlays' yellow (both) are on the page.
  cv::Mat blue, yellow;
  cv::inRange(shot, cv::Scalar(170, 110, 20), cv::Scalar(200, 135, 45), blue);
  cv::inRange(shot, cv::Scalar(0, 200, 200), cv::Scalar(60, 255, 255), yellow);
  EXPECT_GT(cv::countNonZero(blue), 50);
  EXPECT_GT(cv::countNonZero(yellow), 50);
  if (const char* keep = std::getenv("SCAPE_KEEP_SCREENSHOT"); keep != nullptr)
    fs::copy_file(dir.File("shot.png"), keep, fs::copy_options::overwrite_existing);
}

}  // namespace
}  // namespace scape
