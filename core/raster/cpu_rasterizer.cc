#include "core/raster/cpu_rasterizer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace scape {
namespace {

// Vertex flags of one view for the rasterizer.
constexpr uint8_t kDrawable = 1;
constexpr uint8_t kInGuardBand = 2;

// Edge p -> q of a triangle oriented with its interior on the left (E > 0 inside), as
// E(x, y) = a x + b y + c in pixels.
struct Edge {
  double a, b, c;
  bool owned;

  Edge(double px, double py, double qx, double qy) : a(py - qy), b(qx - px), c(px * qy - py * qx) {
    // Interior on the left in (u, v)-with-v-down means a > 0 when q is above p (q.v < p.v).
    owned = a > 0 || (a == 0 && b > 0);
  }
  bool Inside(double e) const { return e > 0 || (e == 0 && owned); }
};

// Fills one triangle given in pixels whose covered pixel centres lie in the box [x0, x1] x
// [y0, y1] (already clipped to the image), by the rule in doubles: the path of triangles reaching
// beyond the guard band. The vertices are ordered so that the signed area (b - a) x (c - a) is
// positive.
void FillTriangle(double ax, double ay, double bx, double by, double cx, double cy, int x0, int x1,
                  int y0, int y1, cv::Mat* mask) {
  const Edge e[3] = {Edge(ax, ay, bx, by), Edge(bx, by, cx, cy), Edge(cx, cy, ax, ay)};
  // Per row, each edge with a != 0 bounds x on one side at -(b y + c) / a; the estimate is refined
  // with the exact predicate.
  double inv_a[3];
  for (int k = 0; k < 3; ++k) inv_a[k] = e[k].a != 0 ? 1.0 / e[k].a : 0;
  for (int y = y0; y <= y1; ++y) {
    double d[3];
    double lo = x0, hi = x1;
    bool empty = false;
    for (int k = 0; k < 3; ++k) {
      d[k] = e[k].b * y + e[k].c;
      if (e[k].a == 0) {
        if (!e[k].Inside(d[k])) empty = true;
        continue;
      }
      const double bound = -d[k] * inv_a[k];
      if (e[k].a > 0) {
        lo = std::max(lo, std::floor(bound));
      } else {
        hi = std::min(hi, std::ceil(bound));
      }
    }
    if (empty || lo > hi) continue;
    int ilo = static_cast<int>(lo), ihi = static_cast<int>(hi);
    const auto inside = [&](int x) {
      return e[0].Inside(e[0].a * x + d[0]) && e[1].Inside(e[1].a * x + d[1]) &&
             e[2].Inside(e[2].a * x + d[2]);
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

// The undirected edges of a face set, each once (lo < hi), with the faces that use it: use =
// 2·face + 1 when the face runs hi → lo in its winding, 2·face when lo → hi. The edges run once
// each way by two faces (all of a closed, consistently oriented manifold mesh) come first, as
// pairs; the others keep a list of uses each.
struct EdgeTopology {
  Faces faces;                     // the face set it was built from, to recognise it again
  std::vector<int32_t> pair_ends;  // lo, hi per paired edge
  std::vector<int32_t> pair_faces;  // the face that runs it lo → hi, then the one running hi → lo
  std::vector<int32_t> ends;        // lo, hi per other edge
  std::vector<int32_t> offsets;     // #other edges + 1, into uses
  std::vector<int32_t> uses;
};

std::unique_ptr<EdgeTopology> BuildTopology(const Faces& faces) {
  auto t = std::make_unique<EdgeTopology>();
  t->faces = faces;
  std::vector<std::array<int32_t, 3>> half;  // lo, hi, use
  half.reserve(3 * static_cast<size_t>(faces.rows()));
  for (int f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int32_t p = faces(f, k), q = faces(f, (k + 1) % 3);
      if (p == q) continue;  // an edge of no length bounds nothing
      half.push_back({std::min(p, q), std::max(p, q), 2 * f + (p > q ? 1 : 0)});
    }
  }
  std::sort(half.begin(), half.end());
  t->offsets.push_back(0);
  for (size_t i = 0, j = 0; i < half.size(); i = j) {
    while (j < half.size() && half[j][0] == half[i][0] && half[j][1] == half[i][1]) ++j;
    // Sorted uses: of two opposite ones, the lo → hi one (even) comes first.
    if (j - i == 2 && (half[i][2] & 1) == 0 && (half[i + 1][2] & 1) == 1) {
      t->pair_ends.insert(t->pair_ends.end(), {half[i][0], half[i][1]});
      t->pair_faces.insert(t->pair_faces.end(), {half[i][2] >> 1, half[i + 1][2] >> 1});
    } else {
      t->ends.insert(t->ends.end(), {half[i][0], half[i][1]});
      for (size_t k = i; k < j; ++k) t->uses.push_back(half[k][2]);
      t->offsets.push_back(static_cast<int32_t>(t->uses.size()));
    }
  }
  return t;
}

// The topology of `faces`, built once per thread and face set (the fitter renders two: the full
// and the low-detail mesh).
const EdgeTopology& TopologyOf(const Faces& faces) {
  constexpr size_t kKept = 4;
  thread_local std::vector<std::unique_ptr<EdgeTopology>> kept;
  const size_t bytes = static_cast<size_t>(faces.size()) * sizeof(int);
  for (const auto& t : kept) {
    if (t->faces.rows() == faces.rows() &&
        (bytes == 0 || std::memcmp(t->faces.data(), faces.data(), bytes) == 0))
      return *t;
  }
  if (kept.size() == kKept) kept.erase(kept.begin());
  kept.push_back(BuildTopology(faces));
  return *kept.back();
}

// ⌈n / m⌉ for m ≠ 0.
int64_t CeilDiv(int64_t n, int64_t m) {
  int64_t q = n / m;
  const int64_t r = n % m;
  if (r != 0 && ((r > 0) == (m > 0))) ++q;
  return q;
}

// The winding accumulator of one view: per pixel row, the change of the number of covering
// triangles at each pixel, and the box of rows and columns it has touched.
struct Winding {
  int32_t* acc = nullptr;  // width × height, all zero outside a call
  int width = 0, height = 0;
  int row_min = std::numeric_limits<int>::max(), row_max = -1;
  int col_min = std::numeric_limits<int>::max();

  // Adds weight w times the edge p → q of a triangle whose interior lies on its left (fixed point):
  // on each pixel row it crosses, the pixels from the first one inside the edge's half-plane on.
  void AddEdge(int64_t px, int64_t py, int64_t qx, int64_t qy, int w) {
    if (py == qy) return;  // a horizontal edge starts or ends no row span
    const int64_t a = py - qy, b = qx - px, c = px * qy - py * qx;
    constexpr int64_t kRound = (int64_t{1} << kSubpixelBits) - 1;
    // Rows Y with min(py, qy) <= Y 2^s < max(py, qy): the top of an edge counts, its bottom not.
    const int64_t lo = std::min(py, qy), hi = std::max(py, qy);
    const int y0 = static_cast<int>(std::max<int64_t>(0, (lo + kRound) >> kSubpixelBits));
    const int y1 =
        static_cast<int>(std::min<int64_t>(height - 1, ((hi + kRound) >> kSubpixelBits) - 1));
    if (y0 > y1) return;
    // An upward edge (a > 0) bounds its triangle's spans on the left and owns its points
    // (E >= 0 inside); a downward one bounds them on the right and does not (E > 0 inside). Either
    // way the span's bound is the first x with a·x·2^s + (b·Y·2^s + c) on the far side of zero:
    // x = ⌈−(b·Y·2^s + c) / (a·2^s)⌉.
    const int delta = a > 0 ? w : -w;
    const int64_t den = a << kSubpixelBits;
    for (int y = y0; y <= y1; ++y) {
      const int64_t d = b * (int64_t{y} << kSubpixelBits) + c;
      const int64_t x = std::max<int64_t>(0, CeilDiv(-d, den));
      if (x >= width) continue;
      acc[static_cast<size_t>(y) * width + x] += delta;
      col_min = std::min(col_min, static_cast<int>(x));
    }
    row_min = std::min(row_min, y0);
    row_max = std::max(row_max, y1);
  }

  // Sets the pixels with a positive count to 255 and clears the accumulator.
  void Resolve(cv::Mat* mask) {
    for (int y = row_min; y <= row_max; ++y) {
      int32_t* row = acc + static_cast<size_t>(y) * width;
      uint8_t* m = mask->ptr<uint8_t>(y);
      int32_t count = 0;
      for (int x = col_min; x < width; ++x) {
        count += row[x];
        row[x] = 0;
        m[x] |= count > 0 ? 255 : 0;
      }
    }
  }
};

RenderStats Rasterize(const ProjectedVertices& projected, const EdgeTopology& topology,
                      bool cull_back_faces, cv::Mat* mask) {
  RenderStats stats;
  stats.views = 1;
  const int width = mask->cols, height = mask->rows;
  const int n = static_cast<int>(projected.uv.rows());
  // Snapped coordinates (units of 1/2^kSubpixelBits px) and flags, per vertex.
  thread_local std::vector<int32_t> fixed_storage;
  thread_local std::vector<uint8_t> flag_storage;
  fixed_storage.resize(2 * static_cast<size_t>(n));
  flag_storage.resize(n);
  // Raw pointers: stores through them may alias a vector's own members, which would have the loops
  // reload those from thread-local storage at every step.
  int32_t* const fixed = fixed_storage.data();
  uint8_t* const flags = flag_storage.data();
  const float* uv = projected.uv.data();
  constexpr float kScale = static_cast<float>(1 << kSubpixelBits);
  for (int i = 0; i < n; ++i) {
    const float u = uv[2 * i], v = uv[2 * i + 1];
    const bool in_band = std::abs(u) < kGuardBandPixels && std::abs(v) < kGuardBandPixels;
    flags[i] = projected.drawable[i] ? (in_band ? kDrawable | kInGuardBand : kDrawable) : 0;
    fixed[2 * i] = in_band ? static_cast<int32_t>(std::lrint(u * kScale)) : 0;
    fixed[2 * i + 1] = in_band ? static_cast<int32_t>(std::lrint(v * kScale)) : 0;
  }
  // Per face, how it is drawn: +1 with its winding's interior on the left of its edges (positive
  // area with v down: a back face), −1 with it on the right (a front face), 0 not by the winding
  // accumulator (culled, degenerate, not drawable, or drawn directly in doubles).
  const Faces& faces = topology.faces;
  const int num_faces = static_cast<int>(faces.rows());
  thread_local std::vector<int8_t> side_storage;
  side_storage.resize(num_faces);
  int8_t* const side = side_storage.data();
  const int* f = faces.data();
  for (int k = 0; k < num_faces; ++k) {
    const int i0 = f[3 * k], i1 = f[3 * k + 1], i2 = f[3 * k + 2];
    const uint8_t all = flags[i0] & flags[i1] & flags[i2];
    side[k] = 0;
    if (!(all & kDrawable)) {
      ++stats.triangles_skipped;
      continue;
    }
    if (all & kInGuardBand) {
      const int64_t ax = fixed[2 * i0], ay = fixed[2 * i0 + 1];
      const int64_t bx = fixed[2 * i1], by = fixed[2 * i1 + 1];
      const int64_t cx = fixed[2 * i2], cy = fixed[2 * i2 + 1];
      const int64_t area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
      // Front faces (counter-clockwise from outside) have area2 < 0 with v pointing down.
      if (area2 == 0 || (cull_back_faces && area2 > 0)) continue;
      ++stats.triangles_drawn;
      side[k] = area2 > 0 ? 1 : -1;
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
      FillTriangle(ax, ay, bx, by, cx, cy, x0, x1, y0, y1, mask);
    }
  }
  // The drawn triangles' coverage counts, summed edge by edge: an edge between two triangles
  // drawn the same way is run in opposite directions by them and cancels, so only the outline of
  // the drawn surface (where a front face meets a back face) is scanned.
  thread_local std::vector<int32_t> acc;
  if (acc.size() < static_cast<size_t>(width) * height)
    acc.resize(static_cast<size_t>(width) * height, 0);
  Winding winding;
  winding.acc = acc.data();
  winding.width = width;
  winding.height = height;
  const auto weight = [side](int32_t use) {
    const int s = side[use >> 1];
    return (use & 1) ? -s : s;
  };
  const auto add = [&](const int32_t* ends, int w) {
    const int lo = ends[0], hi = ends[1];
    winding.AddEdge(fixed[2 * lo], fixed[2 * lo + 1], fixed[2 * hi], fixed[2 * hi + 1], w);
  };
  // The weights of the two-use edges first, in one branch-free pass, then the few that are not
  // zero.
  const int num_pairs = static_cast<int>(topology.pair_ends.size() / 2);
  const int32_t* pair_faces = topology.pair_faces.data();
  thread_local std::vector<int8_t> pair_weight_storage;
  pair_weight_storage.resize(num_pairs);
  int8_t* const pair_weight = pair_weight_storage.data();
#pragma omp simd
  for (int e = 0; e < num_pairs; ++e)
    pair_weight[e] = static_cast<int8_t>(side[pair_faces[2 * e]] - side[pair_faces[2 * e + 1]]);
  for (int e = 0; e < num_pairs; ++e) {
    if (pair_weight[e] != 0) add(&topology.pair_ends[2 * e], pair_weight[e]);
  }
  const size_t num_other = topology.ends.size() / 2;
  for (size_t e = 0; e < num_other; ++e) {
    int w = 0;
    for (int i = topology.offsets[e]; i < topology.offsets[e + 1]; ++i)
      w += weight(topology.uses[i]);
    if (w != 0) add(&topology.ends[2 * e], w);
  }
  winding.Resolve(mask);
  return stats;
}

}  // namespace

RenderStats RasterizeTriangles(const ProjectedVertices& projected, const Faces& faces,
                               bool cull_back_faces, cv::Mat* mask) {
  return Rasterize(projected, TopologyOf(faces), cull_back_faces, mask);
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
  const EdgeTopology& topology = TopologyOf(faces);
  RenderStats total;
  for (size_t i = 0; i < cameras.size(); ++i) {
    ProjectVertices(cameras[i], vertices, &projected);
    const RenderStats view = Rasterize(projected, topology, options_.cull_back_faces, &(*masks)[i]);
    total.views += view.views;
    total.triangles_drawn += view.triangles_drawn;
    total.triangles_skipped += view.triangles_skipped;
  }
  if (stats != nullptr) *stats = total;
  return absl::OkStatus();
}

}  // namespace scape
