#include "core/raster/cpu_rasterizer.h"

#include <cmath>
#include <cstdint>
#include <random>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/camera/camera.h"
#include "core/geometry/mesh.h"
#include "core/geometry/primitives.h"

namespace scape {
namespace {

int64_t Snap(float x) { return std::lrint(static_cast<double>(x) * (1 << kSubpixelBits)); }

// Brute-force reference of the documented rule: every pixel centre tested against the snapped
// triangle with exact integer edge functions.
cv::Mat ReferenceTriangle(const Eigen::Vector2f& a, const Eigen::Vector2f& b,
                          const Eigen::Vector2f& c, int width, int height, bool cull) {
  cv::Mat out(height, width, CV_8UC1, cv::Scalar(0));
  int64_t p[3][2] = {
      {Snap(a.x()), Snap(a.y())}, {Snap(b.x()), Snap(b.y())}, {Snap(c.x()), Snap(c.y())}};
  const int64_t area =
      (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[1][1] - p[0][1]) * (p[2][0] - p[0][0]);
  if (area == 0 || (cull && area > 0)) return out;
  if (area < 0) std::swap(p[1], p[2]);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const int64_t X = int64_t{x} << kSubpixelBits, Y = int64_t{y} << kSubpixelBits;
      bool in = true;
      for (int k = 0; k < 3; ++k) {
        const int64_t* s = p[k];
        const int64_t* e = p[(k + 1) % 3];
        const int64_t cross = (e[0] - s[0]) * (Y - s[1]) - (e[1] - s[1]) * (X - s[0]);
        const bool owned = e[1] < s[1] || (e[1] == s[1] && e[0] > s[0]);
        in = in && (cross > 0 || (cross == 0 && owned));
      }
      if (in) out.at<uint8_t>(y, x) = 255;
    }
  }
  return out;
}

// Distance (pixels) of point p to the segment a-b.
double SegmentDistance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                       const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (a + t * ab - p).norm();
}

ProjectedVertices FromPoints(const std::vector<Eigen::Vector2f>& pts) {
  ProjectedVertices pv;
  pv.uv.resize(static_cast<int>(pts.size()), 2);
  for (size_t i = 0; i < pts.size(); ++i) pv.uv.row(i) = pts[i].transpose();
  pv.drawable.assign(pts.size(), 1);
  pv.num_drawable = static_cast<int>(pts.size());
  return pv;
}

cv::Point2d Centroid(const cv::Mat& mask) {
  const cv::Moments m = cv::moments(mask, true);
  return {m.m10 / m.m00, m.m01 / m.m00};
}

TEST(CpuRasterizerTest, SingleTriangleMatchesPixelCentreInclusion) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<float> ux(-6.0f, 46.0f), uy(-6.0f, 36.0f);
  constexpr int kW = 40, kH = 30;
  int total_pixels = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const std::vector<Eigen::Vector2f> pts = {
        {ux(rng), uy(rng)}, {ux(rng), uy(rng)}, {ux(rng), uy(rng)}};
    const bool cull = trial % 2 == 1;
    Faces faces(1, 3);
    faces << 0, 1, 2;
    cv::Mat mask(kH, kW, CV_8UC1, cv::Scalar(0));
    RasterizeTriangles(FromPoints(pts), faces, cull, &mask);
    const cv::Mat expected = ReferenceTriangle(pts[0], pts[1], pts[2], kW, kH, cull);
    ASSERT_EQ(cv::countNonZero(mask != expected), 0) << "trial " << trial;
    total_pixels += cv::countNonZero(mask);
    // Independent of snapping: centres farther than 1/100 px from every edge follow the unsnapped
    // analytic inclusion (for the front-facing orientation when culling).
    const Eigen::Vector2d a = pts[0].cast<double>(), b = pts[1].cast<double>(),
                          c = pts[2].cast<double>();
    const double area = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    for (int y = 0; y < kH; ++y) {
      for (int x = 0; x < kW; ++x) {
        const Eigen::Vector2d p(x, y);
        const double margin = std::min(
            {SegmentDistance(p, a, b), SegmentDistance(p, b, c), SegmentDistance(p, c, a)});
        if (margin < 0.01) continue;
        const auto side = [&](const Eigen::Vector2d& s, const Eigen::Vector2d& e) {
          return ((e - s).x() * (p - s).y() - (e - s).y() * (p - s).x()) * area > 0;
        };
        const bool inside = side(a, b) && side(b, c) && side(c, a) && !(cull && area > 0);
        ASSERT_EQ(mask.at<uint8_t>(y, x) != 0, inside)
            << "trial " << trial << " pixel " << x << "," << y;
      }
    }
  }
  EXPECT_GT(total_pixels, 10000);  // the triangles did cover pixels
}

TEST(CpuRasterizerTest, SharedEdgesThroughPixelCentresLeaveNoGapsAndNoOverlaps) {
  // A 20 x 20 px square cut into 4 x 4 cells with random diagonals: every vertex and many edges
  // lie exactly on pixel centres.
  std::mt19937_64 rng(5);
  std::vector<Eigen::Vector2f> pts;
  for (int j = 0; j <= 4; ++j) {
    for (int i = 0; i <= 4; ++i) pts.emplace_back(3 + 5 * i, 2 + 5 * j);
  }
  std::vector<Eigen::Vector3i> tris;
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 4; ++i) {
      const int a = j * 5 + i, b = a + 1, c = a + 5, d = a + 6;
      if (rng() % 2) {
        tris.emplace_back(a, c, d);
        tris.emplace_back(a, d, b);
      } else {
        tris.emplace_back(a, c, b);
        tris.emplace_back(b, c, d);
      }
    }
  }
  const ProjectedVertices pv = FromPoints(pts);
  cv::Mat count(30, 30, CV_32SC1, cv::Scalar(0));
  for (const Eigen::Vector3i& t : tris) {
    Faces f(1, 3);
    f.row(0) = t.transpose();
    cv::Mat mask(30, 30, CV_8UC1, cv::Scalar(0));
    RasterizeTriangles(pv, f, /*cull_back_faces=*/false, &mask);
    cv::Mat one;
    mask.convertTo(one, CV_32SC1, 1.0 / 255);
    count += one;
  }
  double max_count;
  cv::minMaxLoc(count, nullptr, &max_count);
  EXPECT_EQ(max_count, 1.0);  // no pixel covered twice
  // Half-open: the left and top sides are owned, the right and bottom ones are not.
  EXPECT_EQ(cv::countNonZero(count), 400);
  EXPECT_EQ(cv::countNonZero(count(cv::Rect(3, 2, 20, 20))), 400);
}

// A whole mesh is drawn edge by edge (only the outline of the drawn faces is scanned): it must set
// exactly the pixels that its faces drawn one at a time set, whatever the mesh. Here: a jittered
// grid with many vertices on pixel centres, some faces flipped, some repeated (edges with three or
// four faces), some degenerate, some with a vertex behind the camera, and one reaching far outside
// the guard band; with and without culling.
TEST(CpuRasterizerTest, AMeshSetsExactlyThePixelsOfItsFacesDrawnOneByOne) {
  std::mt19937_64 rng(23);
  constexpr int kW = 64, kH = 48, kN = 12;
  std::uniform_real_distribution<float> jitter(-1.2f, 1.2f);
  for (int trial = 0; trial < 40; ++trial) {
    std::vector<Eigen::Vector2f> pts;
    for (int j = 0; j <= kN; ++j) {
      for (int i = 0; i <= kN; ++i) {
        Eigen::Vector2f p(-4 + 5.5f * i, -3 + 4.5f * j);
        if (rng() % 3 != 0) p += Eigen::Vector2f(jitter(rng), jitter(rng));
        if (rng() % 4 == 0) p = p.array().round();  // on a pixel centre
        pts.push_back(p);
      }
    }
    std::vector<Eigen::Vector3i> tris;
    for (int j = 0; j < kN; ++j) {
      for (int i = 0; i < kN; ++i) {
        const int a = j * (kN + 1) + i, b = a + 1, c = a + kN + 1, d = c + 1;
        Eigen::Vector3i t0(a, c, d), t1(a, d, b);
        if (rng() % 2) t0 = {a, c, b}, t1 = {b, c, d};
        for (Eigen::Vector3i t : {t0, t1}) {
          const uint64_t r = rng() % 20;
          if (r == 0) std::swap(t[1], t[2]);  // flipped
          if (r == 1) tris.push_back(t);      // repeated
          if (r == 2) t[2] = t[1];            // degenerate
          tris.push_back(t);
        }
      }
    }
    ProjectedVertices pv = FromPoints(pts);
    for (int k = 0; k < 5; ++k) {  // behind the camera
      const size_t v = rng() % pts.size();
      pv.drawable[v] = 0;
      --pv.num_drawable;
    }
    if (trial % 2 == 0) pv.uv.row(rng() % pts.size()) << 5e5f, -3e4f;  // far outside the band
    Faces faces(static_cast<int>(tris.size()), 3);
    for (size_t k = 0; k < tris.size(); ++k) faces.row(k) = tris[k].transpose();
    for (const bool cull : {false, true}) {
      cv::Mat mesh(kH, kW, CV_8UC1, cv::Scalar(0)), one_by_one = mesh.clone();
      const RenderStats stats = RasterizeTriangles(pv, faces, cull, &mesh);
      int64_t drawn = 0, skipped = 0;
      for (int k = 0; k < faces.rows(); ++k) {
        const RenderStats one = RasterizeTriangles(pv, faces.row(k), cull, &one_by_one);
        drawn += one.triangles_drawn;
        skipped += one.triangles_skipped;
      }
      ASSERT_EQ(cv::countNonZero(mesh != one_by_one), 0) << "trial " << trial << " cull " << cull;
      EXPECT_GT(cv::countNonZero(mesh), 500);
      EXPECT_EQ(stats.triangles_drawn, drawn);
      EXPECT_EQ(stats.triangles_skipped, skipped);
      EXPECT_GT(skipped, 0);
      if (trial == 0 && !cull) {
        // And the single faces follow the documented rule (the far vertex aside, which takes the
        // double path): the union of the brute-force reference of each face.
        cv::Mat expected(kH, kW, CV_8UC1, cv::Scalar(0));
        for (const Eigen::Vector3i& t : tris) {
          if (!pv.drawable[t[0]] || !pv.drawable[t[1]] || !pv.drawable[t[2]]) continue;
          const auto at = [&](int v) { return Eigen::Vector2f(pv.uv.row(v).transpose()); };
          expected |= ReferenceTriangle(at(t[0]), at(t[1]), at(t[2]), kW, kH, false);
        }
        EXPECT_EQ(cv::countNonZero(mesh != expected), 0);
      }
    }
  }
}

TEST(CpuRasterizerTest, CullingKeepsFrontFacesOnly) {
  // A world triangle counter-clockwise seen from the camera is front-facing.
  Camera cam = LookAtCamera({0, -3, 0}, {0, 0, 0}, 64, 48, 60);
  Vertices v(3, 3);
  v << -0.5, 0, -0.4, 0.5, 0, -0.4, 0, 0, 0.5;
  Faces faces(1, 3);
  // Normal of (v0, v1, v2) = (v1 - v0) x (v2 - v0) = (1,0,0) x (0.5,0,0.9) = (0,-0.9,0): towards
  // the camera, so this order is counter-clockwise seen from outside = front.
  faces << 0, 1, 2;
  CpuRasterizer culling(CpuRasterizerOptions{.cull_back_faces = true});
  CpuRasterizer all(CpuRasterizerOptions{.cull_back_faces = false});
  std::vector<cv::Mat> masks;
  ASSERT_TRUE(culling.Render(v, faces, {cam}, &masks).ok());
  const int front_area = cv::countNonZero(masks[0]);
  EXPECT_GT(front_area, 150);  // 20 x 18 px / 2
  Faces back(1, 3);
  back << 0, 2, 1;
  ASSERT_TRUE(culling.Render(v, back, {cam}, &masks).ok());
  EXPECT_EQ(cv::countNonZero(masks[0]), 0);
  ASSERT_TRUE(all.Render(v, back, {cam}, &masks).ok());
  EXPECT_EQ(cv::countNonZero(masks[0]), front_area);
}

TEST(CpuRasterizerTest, SphereAreaMatchesProjectedDisk) {
  const double radius = 0.5, distance = 4.0, f = 300;
  const TriMesh sphere = UvSphere({0, 0, 0}, radius, 160, 81);
  ASSERT_EQ(sphere.NumFaces(), 25600);
  const Camera cam = LookAtCamera({distance, 0, 0}, {0, 0, 0}, 320, 240, f);
  CpuRasterizer rasterizer(CpuRasterizerOptions{});
  std::vector<cv::Mat> masks;
  RenderStats stats;
  ASSERT_TRUE(rasterizer.Render(sphere.vertices, sphere.faces, {cam}, &masks, &stats).ok());
  // On the optical axis the outline is a circle of radius f r / sqrt(d^2 - r^2).
  const double rho = f * radius / std::sqrt(distance * distance - radius * radius);
  const double disk = M_PI * rho * rho;
  EXPECT_NEAR(cv::countNonZero(masks[0]) / disk, 1.0, 0.02);
  const cv::Point2d c = Centroid(masks[0]);
  EXPECT_NEAR(c.x, cam.K(0, 2), 0.2);
  EXPECT_NEAR(c.y, cam.K(1, 2), 0.2);
  // Culling sends about half of the triangles.
  EXPECT_GT(stats.triangles_drawn, 25600 * 0.35);
  EXPECT_LT(stats.triangles_drawn, 25600 * 0.6);
  EXPECT_EQ(stats.triangles_skipped, 0);
  EXPECT_EQ(stats.views, 1);
}

TEST(CpuRasterizerTest, CullingDoesNotChangeClosedSilhouettes) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> angle(0, 2 * M_PI), height(-1.0, 1.5);
  CpuRasterizer culling(CpuRasterizerOptions{.cull_back_faces = true});
  CpuRasterizer all(CpuRasterizerOptions{.cull_back_faces = false});
  for (int trial = 0; trial < 4; ++trial) {
    const TriMesh blob = RandomBlob(rng, {0.1, -0.2, 0.3}, 0.6, 96, 49);
    std::vector<Camera> cams;
    for (int k = 0; k < 4; ++k) {
      const double a = angle(rng);
      Camera c = LookAtCamera({3.5 * std::cos(a), 3.5 * std::sin(a), height(rng)}, {0, 0, 0.2}, 320,
                              240, 280);
      c.dist << -0.15, 0.05, 0.001, -0.002, 0.0;
      cams.push_back(c);
    }
    std::vector<cv::Mat> culled, full;
    ASSERT_TRUE(culling.Render(blob.vertices, blob.faces, cams, &culled).ok());
    ASSERT_TRUE(all.Render(blob.vertices, blob.faces, cams, &full).ok());
    for (int k = 0; k < 4; ++k) {
      EXPECT_GT(cv::countNonZero(full[k]), 2000);
      EXPECT_EQ(cv::countNonZero(culled[k] != full[k]), 0) << "trial " << trial << " view " << k;
    }
  }
}

TEST(CpuRasterizerTest, ProjectionFollowsCameraProject) {
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(-1, 1);
  Camera cam = LookAtCamera({0.3, -3, 0.5}, {0, 0, 0}, 640, 480, 500);
  cam.K(0, 1) = 0.7;  // skew
  cam.dist << -0.25, 0.08, 0.002, -0.001, -0.01;
  Vertices v(500, 3);
  for (int i = 0; i < v.rows(); ++i) v.row(i) << u(rng), u(rng), u(rng);
  ProjectedVertices pv;
  ProjectVertices(cam, v, &pv);
  ASSERT_EQ(pv.num_drawable, 500);
  for (int i = 0; i < v.rows(); ++i) {
    const Eigen::Vector2d expected = cam.Project(v.row(i).transpose());
    EXPECT_NEAR(pv.uv(i, 0), expected.x(), 1e-3 + 1e-6 * std::abs(expected.x()));
    EXPECT_NEAR(pv.uv(i, 1), expected.y(), 1e-3 + 1e-6 * std::abs(expected.y()));
  }
}

TEST(CpuRasterizerTest, DistortionMovesTheSilhouetteAsCameraProjectSays) {
  Camera pinhole = LookAtCamera({0, -3, 0}, {0, 0, 0}, 320, 240, 250);
  Camera distorted = pinhole;
  distorted.dist << -0.3, 0.1, 0.003, -0.002, 0.0;
  // A world triangle towards a corner, where distortion is strong: its pixel set is the 2D
  // triangle through the three distorted projections (straight edges, the documented model).
  Vertices tri(3, 3);
  tri << 1.1, 0, 0.4, 1.5, 0, 0.5, 1.25, 0, 0.75;
  Faces face(1, 3);
  face << 0, 1, 2;
  CpuRasterizer rasterizer(CpuRasterizerOptions{.cull_back_faces = false});
  std::vector<cv::Mat> masks;
  ASSERT_TRUE(rasterizer.Render(tri, face, {pinhole, distorted}, &masks).ok());
  for (int k = 0; k < 2; ++k) {
    const Camera& cam = k == 0 ? pinhole : distorted;
    std::vector<Eigen::Vector2f> p;
    for (int i = 0; i < 3; ++i) p.push_back(cam.Project(tri.row(i).transpose()).cast<float>());
    const cv::Mat expected = ReferenceTriangle(p[0], p[1], p[2], cam.width, cam.height, false);
    EXPECT_GT(cv::countNonZero(expected), 200);
    EXPECT_EQ(cv::countNonZero(masks[k] != expected), 0) << "view " << k;
  }
  // A sphere's silhouette moves with its projected centre.
  const Eigen::Vector3d centre(1.5, 0.0, -0.9);
  const TriMesh sphere = UvSphere(centre, 0.1, 64, 33);
  ASSERT_TRUE(rasterizer.Render(sphere.vertices, sphere.faces, {pinhole, distorted}, &masks).ok());
  const cv::Point2d c0 = Centroid(masks[0]), c1 = Centroid(masks[1]);
  const Eigen::Vector2d p0 = pinhole.Project(centre), p1 = distorted.Project(centre);
  ASSERT_GT((p1 - p0).norm(), 5.0);  // the distortion is not negligible here
  EXPECT_NEAR(c1.x - c0.x, p1.x() - p0.x(), 0.5);
  EXPECT_NEAR(c1.y - c0.y, p1.y() - p0.y(), 0.5);
}

TEST(CpuRasterizerTest, ResolutionLevels) {
  std::mt19937_64 rng(23);
  const TriMesh blob = RandomBlob(rng, {0, 0, 0}, 0.6, 128, 65);
  Camera full = LookAtCamera({0.5, -3.2, 0.8}, {0, 0, 0}, 320, 240, 260);
  full.dist << -0.1, 0.02, 0, 0, 0;
  CpuRasterizer rasterizer(CpuRasterizerOptions{});
  std::vector<cv::Mat> masks;
  const std::vector<Camera> levels = {full, full.Scaled(0.5), full.Scaled(0.25)};
  ASSERT_TRUE(rasterizer.Render(blob.vertices, blob.faces, levels, &masks).ok());
  ASSERT_EQ(masks.size(), 3u);
  EXPECT_EQ(masks[1].cols, 160);
  EXPECT_EQ(masks[1].rows, 120);
  EXPECT_EQ(masks[2].cols, 80);
  EXPECT_EQ(masks[2].rows, 60);
  const double area = cv::countNonZero(masks[0]);
  const cv::Point2d c = Centroid(masks[0]);
  for (int level = 1; level < 3; ++level) {
    const double factor = level == 1 ? 0.5 : 0.25;
    EXPECT_NEAR(cv::countNonZero(masks[level]) / (area * factor * factor), 1.0, 0.04);
    const cv::Point2d cl = Centroid(masks[level]);
    EXPECT_NEAR(cl.x, (c.x + 0.5) * factor - 0.5, 0.3);
    EXPECT_NEAR(cl.y, (c.y + 0.5) * factor - 0.5, 0.3);
    // The full mask box-filtered down agrees except along the boundary.
    cv::Mat down;
    cv::resize(masks[0], down, masks[level].size(), 0, 0, cv::INTER_AREA);
    const cv::Mat sure_in = down > 250, sure_out = down < 5;
    EXPECT_EQ(cv::countNonZero(sure_in & (masks[level] == 0)), 0) << "level " << level;
    EXPECT_EQ(cv::countNonZero(sure_out & (masks[level] != 0)), 0) << "level " << level;
  }
}

TEST(CpuRasterizerTest, BadInputIsAnError) {
  const TriMesh sphere = UvSphere({0, 0, 0}, 0.5, 16, 9);
  const Camera cam = LookAtCamera({3, 0, 0}, {0, 0, 0}, 64, 48, 50);
  CpuRasterizer rasterizer(CpuRasterizerOptions{});
  std::vector<cv::Mat> masks;
  Faces bad = sphere.faces;
  bad(7, 1) = sphere.NumVertices();
  absl::Status s = rasterizer.Render(sphere.vertices, bad, {cam}, &masks);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("face 7"), std::string::npos) << s;
  bad(7, 1) = -1;
  EXPECT_EQ(rasterizer.Render(sphere.vertices, bad, {cam}, &masks).code(),
            absl::StatusCode::kInvalidArgument);
  Camera empty = cam;
  empty.width = 0;
  s = rasterizer.Render(sphere.vertices, sphere.faces, {cam, empty}, &masks);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("camera 1"), std::string::npos) << s;
  Camera flipped = cam;
  flipped.K(0, 0) = -50;
  EXPECT_EQ(rasterizer.Render(sphere.vertices, sphere.faces, {flipped}, &masks).code(),
            absl::StatusCode::kInvalidArgument);
  Vertices nan = sphere.vertices;
  nan(3, 2) = std::nan("");
  EXPECT_EQ(rasterizer.Render(nan, sphere.faces, {cam}, &masks).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(rasterizer.Render(sphere.vertices, sphere.faces, {cam}, nullptr).code(),
            absl::StatusCode::kInvalidArgument);
  // No cameras: no masks, no error.
  EXPECT_TRUE(rasterizer.Render(sphere.vertices, sphere.faces, {}, &masks).ok());
  EXPECT_TRUE(masks.empty());
}

TEST(CpuRasterizerTest, TrianglesBehindTheCameraAreSkipped) {
  // A sphere around the camera centre: the half behind it must not be drawn (it would project
  // mirrored), the half in front covers the whole image.
  const Camera cam = LookAtCamera({0, 0, 0}, {1, 0, 0}, 64, 48, 40);
  const TriMesh sphere = UvSphere({0, 0, 0}, 2.0, 32, 17);
  CpuRasterizer rasterizer(CpuRasterizerOptions{.cull_back_faces = false});
  std::vector<cv::Mat> masks;
  RenderStats stats;
  ASSERT_TRUE(rasterizer.Render(sphere.vertices, sphere.faces, {cam}, &masks, &stats).ok());
  EXPECT_GT(stats.triangles_skipped, 0);
  EXPECT_EQ(cv::countNonZero(masks[0]), 64 * 48);
  // A small sphere entirely behind the camera draws nothing.
  const TriMesh behind = UvSphere({-3, 0, 0}, 0.5, 16, 9);
  ASSERT_TRUE(rasterizer.Render(behind.vertices, behind.faces, {cam}, &masks, &stats).ok());
  EXPECT_EQ(stats.triangles_skipped, behind.NumFaces());
  EXPECT_EQ(cv::countNonZero(masks[0]), 0);
}

TEST(CpuRasterizerTest, ReusesMasksAndIsThreadSafe) {
  std::mt19937_64 rng(29);
  const TriMesh blob = RandomBlob(rng, {0, 0, 0}, 0.6, 96, 49);
  std::vector<Camera> cams;
  for (int k = 0; k < 4; ++k) {
    cams.push_back(LookAtCamera({3 * std::cos(k * 1.3), 3 * std::sin(k * 1.3), 0.5}, {0, 0, 0}, 320,
                                240, 260));
  }
  CpuRasterizer rasterizer(CpuRasterizerOptions{});
  std::vector<cv::Mat> reference;
  ASSERT_TRUE(rasterizer.Render(blob.vertices, blob.faces, cams, &reference).ok());
  std::vector<cv::Mat> masks;
  ASSERT_TRUE(rasterizer.Render(blob.vertices, blob.faces, cams, &masks).ok());
  const uint8_t* data = masks[2].data;
  const TriMesh sphere = UvSphere({0, 0, 0}, 0.3, 32, 17);
  ASSERT_TRUE(rasterizer.Render(sphere.vertices, sphere.faces, cams, &masks).ok());
  ASSERT_TRUE(rasterizer.Render(blob.vertices, blob.faces, cams, &masks).ok());
  EXPECT_EQ(masks[2].data, data);  // the buffer was reused
  for (int k = 0; k < 4; ++k) EXPECT_EQ(cv::countNonZero(masks[k] != reference[k]), 0);

  std::vector<std::vector<cv::Mat>> results(4);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int rep = 0; rep < 20; ++rep) {
        if (!rasterizer.Render(blob.vertices, blob.faces, cams, &results[t]).ok()) return;
      }
    });
  }
  for (std::thread& t : threads) t.join();
  for (int t = 0; t < 4; ++t) {
    ASSERT_EQ(results[t].size(), 4u);
    for (int k = 0; k < 4; ++k) EXPECT_EQ(cv::countNonZero(results[t][k] != reference[k]), 0);
  }
}

}  // namespace
}  // namespace scape
