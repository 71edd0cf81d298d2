#include "core/fit/cpu_rasterizer.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace scape {
namespace {

// Vertex flags of one view for the rasterizer.
constexpr uint8_t kDrawable = 1;
constexpr uint8_t kInGuardBand = 2;

// Edge p -> q of a triangle oriented with its interior on the left (E > 0 inside), as
// E(x, y) = a x + b y + c with (x, y) in the coordinate units of T.
template <typename T>
struct Edge {
  T a, b, c;
  bool owned;

  Edge(T px, T py, T qx, T qy) : a(py - qy), b(qx - px), c(px * qy - py * qx) {
    // Interior on the left in (u, v)-with-v-down means a > 0 when q is above p (q.v < p.v).
    owned = a > 0 || (a == 0 && b > 0);
  }
  bool Inside(T e) const { return e > 0 || (e == 0 && owned); }
};

// Fills one triangle (vertices in units of 1/scale pixel) whose covered pixel centres lie in the
// box [x0, x1] x [y0, y1] (already clipped to the image). The vertices are ordered so that the
// signed area (b - a) x (c - a) is positive.
template <typename T>
void FillTriangle(T ax, T ay, T bx, T by, T cx, T cy, T scale, int x0, int x1, int y0, int y1,
                  cv::Mat* mask) {
  const Edge<T> e[3] = {Edge<T>(ax, ay, bx, by), Edge<T>(bx, by, cx, cy), Edge<T>(cx, cy, ax, ay)};
  if (x0 == x1 && y0 == y1) {  // the common case of a small triangle: one candidate centre
    const T x = static_cast<T>(x0) * scale, y = static_cast<T>(y0) * scale;
    bool in = true;
    for (const Edge<T>& edge : e) in = in && edge.Inside(edge.a * x + (edge.b * y + edge.c));
    if (in) mask->ptr<uint8_t>(y0)[x0] = 255;
    return;
  }
  // Per row, each edge with a != 0 bounds x on one side at -(b y + c) / a (in pixels after dividing
  // by scale); the estimate from floating point is refined with the exact predicate.
  double inv_a[3];
  for (int k = 0; k < 3; ++k) {
    inv_a[k] = e[k].a != 0 ? 1.0 / (static_cast<double>(e[k].a) * static_cast<double>(scale)) : 0;
  }
  for (int y = y0; y <= y1; ++y) {
    const T ys = static_cast<T>(y) * scale;
    T d[3];
    double lo = x0, hi = x1;
    bool empty = false;
    for (int k = 0; k < 3; ++k) {
      d[k] = e[k].b * ys + e[k].c;
      if (e[k].a == 0) {
        if (!e[k].Inside(d[k])) empty = true;
        continue;
      }
      const double bound = -static_cast<double>(d[k]) * inv_a[k];
      if (e[k].a > 0) {
        lo = std::max(lo, std::floor(bound));
      } else {
        hi = std::min(hi, std::ceil(bound));
      }
    }
    if (empty || lo > hi) continue;
    int ilo = static_cast<int>(lo), ihi = static_cast<int>(hi);
    const auto inside = [&](int x) {
      const T xs = static_cast<T>(x) * scale;
      return e[0].Inside(e[0].a * xs + d[0]) && e[1].Inside(e[1].a * xs + d[1]) &&
             e[2].Inside(e[2].a * xs + d[2]);
    };
    while (ilo <= ihi && !inside(ilo)) ++ilo;
    while (ihi >= ilo && !inside(ihi)) --ihi;
    if (ilo <= ihi) std::memset(mask->ptr<uint8_t>(y) + ilo, 255, ihi - ilo + 1);
  }
}

// Pixel-centre box of a triangle with coordinates in pixels, clipped to the image; false if empty.
bool PixelBox(double min_x, double max_x, double min_y, double max_y, int width, int height,
              int* x0, int* x1, int* y0, int* y1) {
  const double lx = std::max(0.0, std::ceil(min_x)), hx = std::min(width - 1.0, std::floor(max_x));
  const double ly = std::max(0.0, std::ceil(min_y)), hy = std::min(height - 1.0, std::floor(max_y));
  if (!(lx <= hx && ly <= hy)) return false;
  *x0 = static_cast<int>(lx);
  *x1 = static_cast<int>(hx);
  *y0 = static_cast<int>(ly);
  *y1 = static_cast<int>(hy);
  return true;
}

}  // namespace

RenderStats RasterizeTriangles(const ProjectedVertices& projected, const Faces& faces,
                               bool cull_back_faces, cv::Mat* mask) {
  RenderStats stats;
  stats.views = 1;
  const int width = mask->cols, height = mask->rows;
  const int n = static_cast<int>(projected.uv.rows());
  // Snapped coordinates (units of 1/2^kSubpixelBits px) and flags, per vertex.
  thread_local std::vector<int32_t> fixed;
  thread_local std::vector<uint8_t> flags;
  fixed.resize(2 * static_cast<size_t>(n));
  flags.resize(n);
  const float* uv = projected.uv.data();
  constexpr float kScale = static_cast<float>(1 << kSubpixelBits);
  for (int i = 0; i < n; ++i) {
    const float u = uv[2 * i], v = uv[2 * i + 1];
    const bool in_band = std::abs(u) < kGuardBandPixels && std::abs(v) < kGuardBandPixels;
    flags[i] = projected.drawable[i] ? (in_band ? kDrawable | kInGuardBand : kDrawable) : 0;
    fixed[2 * i] = in_band ? static_cast<int32_t>(std::lrint(u * kScale)) : 0;
    fixed[2 * i + 1] = in_band ? static_cast<int32_t>(std::lrint(v * kScale)) : 0;
  }
  const int* f = faces.data();
  const int num_faces = static_cast<int>(faces.rows());
  for (int k = 0; k < num_faces; ++k) {
    int i0 = f[3 * k], i1 = f[3 * k + 1], i2 = f[3 * k + 2];
    const uint8_t all = flags[i0] & flags[i1] & flags[i2];
    if (!(all & kDrawable)) {
      ++stats.triangles_skipped;
      continue;
    }
    if (all & kInGuardBand) {
      int64_t ax = fixed[2 * i0], ay = fixed[2 * i0 + 1];
      int64_t bx = fixed[2 * i1], by = fixed[2 * i1 + 1];
      int64_t cx = fixed[2 * i2], cy = fixed[2 * i2 + 1];
      const int64_t area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
      // Front faces (counter-clockwise from outside) have area2 < 0 with v pointing down.
      if (area2 == 0 || (cull_back_faces && area2 > 0)) continue;
      ++stats.triangles_drawn;
      constexpr int64_t kRound = (int64_t{1} << kSubpixelBits) - 1;
      const int64_t min_x = std::min({ax, bx, cx}), max_x = std::max({ax, bx, cx});
      const int64_t min_y = std::min({ay, by, cy}), max_y = std::max({ay, by, cy});
      // Centres X with min_x <= X 2^s <= max_x (arithmetic shifts round towards -inf).
      const int64_t x0 = std::max<int64_t>(0, (min_x + kRound) >> kSubpixelBits);
      const int64_t x1 = std::min<int64_t>(width - 1, max_x >> kSubpixelBits);
      const int64_t y0 = std::max<int64_t>(0, (min_y + kRound) >> kSubpixelBits);
      const int64_t y1 = std::min<int64_t>(height - 1, max_y >> kSubpixelBits);
      if (x0 > x1 || y0 > y1) continue;
      if (area2 < 0) {
        std::swap(bx, cx);
        std::swap(by, cy);
      }
      FillTriangle<int64_t>(ax, ay, bx, by, cx, cy, int64_t{1} << kSubpixelBits,
                            static_cast<int>(x0), static_cast<int>(x1), static_cast<int>(y0),
                            static_cast<int>(y1), mask);
    } else {
      double ax = uv[2 * i0], ay = uv[2 * i0 + 1];
      double bx = uv[2 * i1], by = uv[2 * i1 + 1];
      double cx = uv[2 * i2], cy = uv[2 * i2 + 1];
      const double area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
      if (!(area2 != 0) || (cull_back_faces && area2 > 0)) continue;
      ++stats.triangles_drawn;
      int x0, x1, y0, y1;
      if (!PixelBox(std::min({ax, bx, cx}), std::max({ax, bx, cx}), std::min({ay, by, cy}),
                    std::max({ay, by, cy}), width, height, &x0, &x1, &y0, &y1)) {
        continue;
      }
      if (area2 < 0) {
        std::swap(bx, cx);
        std::swap(by, cy);
      }
      FillTriangle<double>(ax, ay, bx, by, cx, cy, 1.0, x0, x1, y0, y1, mask);
    }
  }
  return stats;
}

absl::StatusOr<std::unique_ptr<CpuRasterizer>> CpuRasterizer::Create(
    const CpuRasterizerOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  return std::make_unique<CpuRasterizer>(options);
}

absl::Status CpuRasterizer::Render(const Vertices& vertices, const Faces& faces,
                                   const std::vector<Camera>& cameras, std::vector<cv::Mat>* masks,
                                   RenderStats* stats) {
  if (absl::Status s = ValidateRenderInput(vertices, faces, cameras, masks); !s.ok()) return s;
  PrepareMasks(cameras, masks);
  thread_local ProjectedVertices projected;
  RenderStats total;
  for (size_t i = 0; i < cameras.size(); ++i) {
    ProjectVertices(cameras[i], vertices, &projected);
    const RenderStats view =
        RasterizeTriangles(projected, faces, options_.cull_back_faces, &(*masks)[i]);
    total.views += view.views;
    total.triangles_drawn += view.triangles_drawn;
    total.triangles_skipped += view.triangles_skipped;
  }
  if (stats != nullptr) *stats = total;
  return absl::OkStatus();
}

}  // namespace scape
