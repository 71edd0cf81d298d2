#include "render/osmesa_renderer.h"

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/camera/camera.h"
#include "core/raster/cpu_rasterizer.h"
#include "core/geometry/mesh.h"
#include "core/geometry/primitives.h"

extern char** environ;

namespace scape {
namespace {

// Four distorted 320x240 cameras around the origin (random heights, skew), each followed by its
// half and quarter resolution versions: 12 cameras of three sizes.
std::vector<Camera> RigWithLevels(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> height(-0.8, 1.2), jitter(-0.3, 0.3);
  std::vector<Camera> cams;
  for (int k = 0; k < 4; ++k) {
    const double a = k * M_PI / 2 + jitter(rng);
    Camera c = LookAtCamera({3.4 * std::cos(a), 3.4 * std::sin(a), height(rng)},
                            {jitter(rng) * 0.3, jitter(rng) * 0.3, 0}, 320, 240, 270);
    c.K(0, 1) = 0.4;
    c.dist << -0.22, 0.06, 0.002 * (k - 1.5), -0.001 * k, 0.005;
    cams.push_back(c);
    cams.push_back(c.Scaled(0.5));
    cams.push_back(c.Scaled(0.25));
  }
  return cams;
}

// Driver, llvmpipe threads, culling and single draw from SCAPE_OSMESA_TEST_CONFIG
// ("driver:threads"), as the subprocess test sets it; llvmpipe with 0 threads otherwise.
OsmesaRendererOptions TestOptions() {
  OsmesaRendererOptions o;
  const char* env = std::getenv("SCAPE_OSMESA_TEST_CONFIG");
  if (env == nullptr) return o;
  const std::string config = env;
  const size_t colon = config.find(':');
  const std::string driver = config.substr(0, colon);
  o.driver = driver == "softpipe" ? OsmesaDriver::kSoftpipe : OsmesaDriver::kLlvmpipe;
  if (colon != std::string::npos) o.llvmpipe_threads = std::atoi(config.c_str() + colon + 1);
  return o;
}

// Creates the renderer or fails the test with OSMesa's reason.
std::unique_ptr<OsmesaRenderer> MakeRenderer(bool cull, bool single_draw) {
  OsmesaRendererOptions o = TestOptions();
  o.cull_back_faces = cull;
  o.single_draw = single_draw;
  absl::StatusOr<std::unique_ptr<OsmesaRenderer>> r = OsmesaRenderer::Create(o);
  EXPECT_TRUE(r.ok()) << "OSMesa renderer unavailable: " << r.status();
  return r.ok() ? std::move(*r) : nullptr;
}

// Every pixel where the masks differ lies within 1 px of the CPU mask's boundary (its 3x3
// neighbourhood holds both values), and such pixels are a small part of that boundary band.
// `max_pinholes`: isolated background pixels allowed inside GL's silhouette (softpipe with
// culling leaves a few where adjacent triangles meet: its rasterizer is not watertight).
void ExpectAgreeOnBoundary(const cv::Mat& gl, const cv::Mat& cpu, const std::string& label,
                           int max_pinholes = 0) {
  ASSERT_EQ(gl.size(), cpu.size()) << label;
  ASSERT_EQ(gl.type(), CV_8UC1) << label;
  cv::Mat dilated, eroded;
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, {3, 3});
  cv::dilate(cpu, dilated, kernel, {-1, -1}, 1, cv::BORDER_REPLICATE);
  cv::erode(cpu, eroded, kernel, {-1, -1}, 1, cv::BORDER_REPLICATE);
  const cv::Mat band = dilated != eroded;
  const cv::Mat diff = gl != cpu;
  cv::Mat off = diff & ~band;
  // Pinholes: GL background pixels whose 8 neighbours are all GL foreground.
  cv::Mat neighbours;
  cv::boxFilter(gl / 255, neighbours, CV_32F, {3, 3}, {-1, -1}, false, cv::BORDER_REPLICATE);
  const cv::Mat pinholes = off & (gl == 0) & (neighbours > 7.5f);
  EXPECT_LE(cv::countNonZero(pinholes), max_pinholes) << label << ": pinholes in GL's mask";
  off &= ~pinholes;
  if (cv::countNonZero(off) > 0) {
    std::vector<cv::Point> where;
    cv::findNonZero(off, where);
    ADD_FAILURE() << label << ": " << where.size() << " differences off the boundary, first at ("
                  << where[0].x << ", " << where[0].y << "): GL " << int(gl.at<uint8_t>(where[0]))
                  << ", CPU " << int(cpu.at<uint8_t>(where[0]));
  }
  EXPECT_LE(cv::countNonZero(diff), std::max(4, cv::countNonZero(band) / 20)) << label;
  EXPECT_GT(cv::countNonZero(cpu), 30) << label << ": the test shape is not in view";
  EXPECT_EQ(cv::countNonZero((gl != 0) & (gl != 255)), 0) << label << ": values other than 0, 255";
}

void ExpectAgree(const std::vector<cv::Mat>& gl, const std::vector<cv::Mat>& cpu,
                 const std::string& label, bool cull) {
  ASSERT_EQ(gl.size(), cpu.size()) << label;
  const int max_pinholes = cull && TestOptions().driver == OsmesaDriver::kSoftpipe ? 3 : 0;
  for (size_t i = 0; i < gl.size(); ++i) {
    ExpectAgreeOnBoundary(gl[i], cpu[i], label + " view " + std::to_string(i), max_pinholes);
  }
}

TEST(OsmesaRendererTest, CreatesAContextWithTheRequestedDriver) {
  const OsmesaRendererOptions o = TestOptions();
  absl::StatusOr<std::unique_ptr<OsmesaRenderer>> r = OsmesaRenderer::Create(o);
  ASSERT_TRUE(r.ok()) << "OSMesa cannot create a context here: " << r.status();
  EXPECT_NE((*r)->gl_renderer().find(o.driver == OsmesaDriver::kSoftpipe ? "softpipe" : "llvmpipe"),
            std::string::npos)
      << (*r)->gl_renderer();
  // The process is now fixed to that driver: asking for the other one is refused with a reason.
  OsmesaRendererOptions other = o;
  other.driver =
      o.driver == OsmesaDriver::kSoftpipe ? OsmesaDriver::kLlvmpipe : OsmesaDriver::kSoftpipe;
  const absl::StatusOr<std::unique_ptr<OsmesaRenderer>> refused = OsmesaRenderer::Create(other);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition) << refused.status();
  OsmesaRendererOptions bad = o;
  bad.llvmpipe_threads = 99;
  EXPECT_EQ(OsmesaRenderer::Create(bad).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(OsmesaRendererTest, SphereAgreesWithCpuRasterizer) {
  std::mt19937_64 rng(41);
  const TriMesh sphere = UvSphere({0.05, -0.1, 0.2}, 0.7, 160, 81);
  const std::vector<Camera> cams = RigWithLevels(rng);
  CpuRasterizer cpu(CpuRasterizerOptions{});
  std::vector<cv::Mat> expected;
  ASSERT_TRUE(cpu.Render(sphere.vertices, sphere.faces, cams, &expected).ok());
  for (const bool cull : {true, false}) {
    for (const bool single : {false, true}) {
      auto gl = MakeRenderer(cull, single);
      ASSERT_NE(gl, nullptr);
      std::vector<cv::Mat> masks;
      const absl::Status s = gl->Render(sphere.vertices, sphere.faces, cams, &masks);
      ASSERT_TRUE(s.ok()) << s;
      ExpectAgree(masks, expected, absl::StrCat("sphere cull=", cull, " single_draw=", single),
                  cull);
    }
  }
}

TEST(OsmesaRendererTest, RandomBlobsAgreeWithCpuRasterizer) {
  std::mt19937_64 rng(43);
  CpuRasterizer cpu(CpuRasterizerOptions{});
  auto gl = MakeRenderer(/*cull=*/true, /*single_draw=*/false);
  auto gl_single = MakeRenderer(/*cull=*/true, /*single_draw=*/true);
  ASSERT_NE(gl, nullptr);
  ASSERT_NE(gl_single, nullptr);
  for (int trial = 0; trial < 3; ++trial) {
    const TriMesh blob = RandomBlob(rng, {0, 0, 0.1}, 0.75, 120, 61);
    const std::vector<Camera> cams = RigWithLevels(rng);
    std::vector<cv::Mat> expected, masks;
    ASSERT_TRUE(cpu.Render(blob.vertices, blob.faces, cams, &expected).ok());
    ASSERT_TRUE(gl->Render(blob.vertices, blob.faces, cams, &masks).ok());
    ExpectAgree(masks, expected, absl::StrCat("blob ", trial), true);
    // Single draw needs cameras of one size: the full-resolution ones.
    std::vector<Camera> full;
    std::vector<cv::Mat> expected_full;
    for (size_t i = 0; i < cams.size(); i += 3) {
      full.push_back(cams[i]);
      expected_full.push_back(expected[i]);
    }
    ASSERT_TRUE(gl_single->Render(blob.vertices, blob.faces, full, &masks).ok());
    ExpectAgree(masks, expected_full, absl::StrCat("blob single draw ", trial), true);
  }
}

TEST(OsmesaRendererTest, ManyViewsWrapOntoSeveralAtlasRows) {
  std::mt19937_64 rng(47);
  const TriMesh blob = RandomBlob(rng, {0, 0, 0}, 0.7, 64, 33);
  std::vector<Camera> cams;
  for (int k = 0; k < 16; ++k) {
    const double a = 2 * M_PI * k / 16;
    Camera c =
        LookAtCamera({3 * std::cos(a), 3 * std::sin(a), 0.3 * (k % 3)}, {0, 0, 0}, 640, 480, 500);
    c.dist << -0.1, 0.01, 0, 0, 0;
    cams.push_back(c);
  }
  CpuRasterizer cpu(CpuRasterizerOptions{});
  std::vector<cv::Mat> expected, masks;
  ASSERT_TRUE(cpu.Render(blob.vertices, blob.faces, cams, &expected).ok());
  for (const bool single : {false, true}) {
    auto gl = MakeRenderer(true, single);
    ASSERT_NE(gl, nullptr);
    const absl::Status s = gl->Render(blob.vertices, blob.faces, cams, &masks);
    ASSERT_TRUE(s.ok()) << s;
    ExpectAgree(masks, expected, absl::StrCat("16 views single_draw=", single), true);
  }
}

TEST(OsmesaRendererTest, CullingKeepsFrontFacesOnly) {
  // Normal (v1 - v0) x (v2 - v0) = (0, -0.9, 0) points at the camera: counter-clockwise from
  // outside, front-facing.
  const Camera cam = LookAtCamera({0, -3, 0}, {0, 0, 0}, 64, 48, 60);
  Vertices v(3, 3);
  v << -0.5, 0, -0.4, 0.5, 0, -0.4, 0, 0, 0.5;
  Faces front(1, 3), back(1, 3);
  front << 0, 1, 2;
  back << 0, 2, 1;
  auto culling = MakeRenderer(/*cull=*/true, /*single_draw=*/false);
  ASSERT_NE(culling, nullptr);
  CpuRasterizer cpu(CpuRasterizerOptions{});
  std::vector<cv::Mat> masks, expected;
  ASSERT_TRUE(cpu.Render(v, front, {cam}, &expected).ok());
  ASSERT_TRUE(culling->Render(v, front, {cam}, &masks).ok());
  EXPECT_GT(cv::countNonZero(masks[0]), 150);
  ExpectAgreeOnBoundary(masks[0], expected[0], "front triangle");
  ASSERT_TRUE(culling->Render(v, back, {cam}, &masks).ok());
  EXPECT_EQ(cv::countNonZero(masks[0]), 0);
}

TEST(OsmesaRendererTest, TrianglesBehindTheCameraAreSkipped) {
  const Camera cam = LookAtCamera({0, 0, 0}, {1, 0, 0}, 64, 48, 40);
  const TriMesh sphere = UvSphere({0, 0, 0}, 2.0, 32, 17);
  auto gl = MakeRenderer(/*cull=*/false, /*single_draw=*/false);
  ASSERT_NE(gl, nullptr);
  std::vector<cv::Mat> masks;
  RenderStats stats;
  ASSERT_TRUE(gl->Render(sphere.vertices, sphere.faces, {cam}, &masks, &stats).ok());
  EXPECT_GT(stats.triangles_skipped, 0);
  EXPECT_EQ(cv::countNonZero(masks[0]), 64 * 48);
  const TriMesh behind = UvSphere({-3, 0, 0}, 0.5, 16, 9);
  ASSERT_TRUE(gl->Render(behind.vertices, behind.faces, {cam}, &masks, &stats).ok());
  EXPECT_EQ(stats.triangles_skipped, behind.NumFaces());
  EXPECT_EQ(cv::countNonZero(masks[0]), 0);
}

TEST(OsmesaRendererTest, ReusesTheMasksVector) {
  std::mt19937_64 rng(53);
  const TriMesh blob = RandomBlob(rng, {0, 0, 0}, 0.7, 96, 49);
  const TriMesh small = UvSphere({0, 0, 0}, 0.2, 32, 17);
  const std::vector<Camera> cams = RigWithLevels(rng);
  auto gl = MakeRenderer(true, false);
  ASSERT_NE(gl, nullptr);
  std::vector<cv::Mat> reference, masks;
  ASSERT_TRUE(gl->Render(blob.vertices, blob.faces, cams, &reference).ok());
  ASSERT_TRUE(gl->Render(small.vertices, small.faces, cams, &masks).ok());
  std::vector<const uint8_t*> data;
  for (const cv::Mat& m : masks) data.push_back(m.data);
  ASSERT_TRUE(gl->Render(blob.vertices, blob.faces, cams, &masks).ok());
  for (size_t i = 0; i < cams.size(); ++i) {
    EXPECT_EQ(masks[i].data, data[i]) << "view " << i << " was reallocated";
    EXPECT_EQ(cv::countNonZero(masks[i] != reference[i]), 0) << "view " << i;
  }
  // A region of a larger image is written in place too (row stride != width).
  cv::Mat big(300, 400, CV_8UC1, cv::Scalar(77));
  std::vector<cv::Mat> roi = {big(cv::Rect(10, 20, 320, 240))};
  ASSERT_TRUE(gl->Render(blob.vertices, blob.faces, {cams[0]}, &roi).ok());
  EXPECT_EQ(roi[0].data, big.data + 20 * big.step + 10);
  EXPECT_EQ(cv::countNonZero(roi[0] != reference[0]), 0);
  EXPECT_EQ(big.at<uint8_t>(5, 5), 77);  // outside the region: untouched
}

TEST(OsmesaRendererTest, SeveralThreadsRenderingAtOnceGiveTheSameMasks) {
  std::mt19937_64 rng(59);
  std::vector<TriMesh> meshes;
  for (int k = 0; k < 3; ++k) meshes.push_back(RandomBlob(rng, {0, 0, 0}, 0.6 + 0.1 * k, 96, 49));
  const std::vector<Camera> cams = RigWithLevels(rng);
  auto gl = MakeRenderer(true, false);
  ASSERT_NE(gl, nullptr);
  std::vector<std::vector<cv::Mat>> reference(meshes.size());
  for (size_t k = 0; k < meshes.size(); ++k) {
    ASSERT_TRUE(gl->Render(meshes[k].vertices, meshes[k].faces, cams, &reference[k]).ok());
  }
  constexpr int kThreads = 3, kRepeats = 15;
  std::vector<int> mismatches(kThreads, 0), failures(kThreads, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      std::vector<cv::Mat> masks;
      for (int rep = 0; rep < kRepeats; ++rep) {
        const int k = (t + rep) % static_cast<int>(meshes.size());
        if (!gl->Render(meshes[k].vertices, meshes[k].faces, cams, &masks).ok()) {
          ++failures[t];
          continue;
        }
        for (size_t i = 0; i < cams.size(); ++i) {
          if (cv::countNonZero(masks[i] != reference[k][i]) != 0) ++mismatches[t];
        }
      }
    });
  }
  for (std::thread& th : threads) th.join();
  for (int t = 0; t < kThreads; ++t) {
    EXPECT_EQ(failures[t], 0) << "thread " << t;
    EXPECT_EQ(mismatches[t], 0) << "thread " << t;
  }
}

TEST(OsmesaRendererTest, BadInputIsAnError) {
  const TriMesh sphere = UvSphere({0, 0, 0}, 0.5, 16, 9);
  const Camera cam = LookAtCamera({3, 0, 0}, {0, 0, 0}, 64, 48, 50);
  auto gl = MakeRenderer(true, false);
  ASSERT_NE(gl, nullptr);
  std::vector<cv::Mat> masks;
  Faces bad = sphere.faces;
  bad(3, 2) = sphere.NumVertices() + 5;
  EXPECT_EQ(gl->Render(sphere.vertices, bad, {cam}, &masks).code(),
            absl::StatusCode::kInvalidArgument);
  Camera empty = cam;
  empty.height = 0;
  EXPECT_EQ(gl->Render(sphere.vertices, sphere.faces, {empty}, &masks).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(gl->Render(sphere.vertices, sphere.faces, {cam}, nullptr).code(),
            absl::StatusCode::kInvalidArgument);
  // Still works afterwards.
  ASSERT_TRUE(gl->Render(sphere.vertices, sphere.faces, {cam}, &masks).ok());
  EXPECT_GT(cv::countNonZero(masks[0]), 100);
}

// Driver and thread count are fixed per process: re-run the agreement and threading tests in
// child processes for softpipe and for multi-threaded llvmpipe.
TEST(OsmesaRendererTest, OtherDriversAndThreadCountsInSubprocesses) {
  if (std::getenv("SCAPE_OSMESA_TEST_CONFIG") != nullptr) GTEST_SKIP() << "already a child";
  char exe[4096];
  const ssize_t n = readlink("/proc/self/exe", exe, sizeof(exe) - 1);
  ASSERT_GT(n, 0);
  exe[n] = 0;
  for (const std::string config : {"softpipe:0", "llvmpipe:2"}) {
    std::vector<std::string> env_strings;
    for (char** e = environ; *e != nullptr; ++e) {
      if (std::string(*e).rfind("SCAPE_OSMESA_TEST_CONFIG=", 0) != 0) env_strings.push_back(*e);
    }
    env_strings.push_back("SCAPE_OSMESA_TEST_CONFIG=" + config);
    std::vector<char*> env;
    for (std::string& s : env_strings) env.push_back(s.data());
    env.push_back(nullptr);
    std::string filter =
        "--gtest_filter=OsmesaRendererTest.CreatesAContextWithTheRequestedDriver:"
        "OsmesaRendererTest.SphereAgreesWithCpuRasterizer:"
        "OsmesaRendererTest.RandomBlobsAgreeWithCpuRasterizer:"
        "OsmesaRendererTest.SeveralThreadsRenderingAtOnceGiveTheSameMasks";
    std::string quiet = "--gtest_brief=1";
    std::vector<char*> argv = {exe, filter.data(), quiet.data(), nullptr};
    pid_t pid;
    ASSERT_EQ(posix_spawn(&pid, exe, nullptr, nullptr, argv.data(), env.data()), 0);
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
        << "the OSMesa tests failed with " << config << " (see the child's output above)";
  }
}

}  // namespace
}  // namespace scape
