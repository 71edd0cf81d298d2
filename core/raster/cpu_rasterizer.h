#pragma once

// The CPU reference rasterizer of silhouettes: exact pixel-centre inclusion in fixed point, one
// thread per call, no GL. It is the renderer of core tests (the "CPU fake" of DESIGN.md) and the
// default production backend, being faster than OSMesa on this load (render_bench; docs/tuning.md).
//
// Rule (in addition to the conventions of core/raster/silhouette_renderer.h): projected vertices are
// snapped to 1/2^kSubpixelBits pixel (round to nearest, as GL rasterizers such as llvmpipe do);
// a pixel is foreground when its centre is strictly inside a snapped triangle, or on an edge the
// triangle owns: with the triangle's edges p -> q oriented so that (q - p) x (x - p) > 0 for
// interior points x, the edge is owned when q.v < p.v, or q.v == p.v and q.u > p.u. The two
// triangles sharing an edge see it with opposite directions, so exactly one owns it: no gaps, no
// overlaps.
// Evaluation is in exact 64-bit integers for triangles whose vertices lie within kGuardBandPixels
// of the origin; larger triangles (vertices very close to the camera plane) use doubles on the
// unsnapped coordinates (same rule, ties then subject to rounding).
//
// How: by the rule, on each pixel row a triangle covers the centres from its left edge's first one
// (inclusive) to its right edge's (exclusive), the rows from its top (inclusive) to its bottom
// (exclusive). So the number of triangles covering each pixel is a sum over their edges: +1 from
// a left edge's first centre on, −1 from a right edge's, summed along the row. An edge shared by
// two triangles drawn the same way (two front faces) is left in one and right in the other, with
// the same first centre, and cancels: only the edges where the drawn faces end are scanned (the
// outline of the front-facing surface, a few percent of a body's edges), and a pixel is foreground
// when its count is positive. The faces' edges and who uses them are built once per thread and
// face set. Exactly the per-triangle result (tests/raster/cpu_rasterizer_test.cc checks it against
// the faces drawn one by one and against a brute-force reference of the rule); faster than filling
// each triangle (render_bench; docs/tuning.md).

#include <memory>

#include <opencv2/core/mat.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/raster/silhouette_renderer.h"

namespace scape {

// Subpixel precision of snapped vertices, bits (8: 1/256 px, as llvmpipe).
inline constexpr int kSubpixelBits = 8;
// Vertices with |u| or |v| at or beyond this (pixels) make their triangle use the double path.
inline constexpr float kGuardBandPixels = 32768.0f;

struct CpuRasterizerOptions {
  // Skip triangles facing away from the camera (clockwise on screen with v down, i.e. seen from
  // inside). Leaves a closed mesh's silhouette unchanged; it no longer saves time, since the edges
  // between two back faces cancel as those between two front faces do.
  bool cull_back_faces = true;

  // Nothing can be out of range today; kept for the factory's contract.
  absl::Status Validate() const { return absl::OkStatus(); }
};

// Fills the drawable triangles of one view into `mask` (CV_8UC1; covered pixels set to 255, others
// untouched) by the rule above. `projected` holds #V vertices as ProjectVertices makes them, faces
// index into them (not re-checked: call ValidateRenderInput first). Triangles with a non-drawable
// vertex count as skipped; degenerate (zero-area after snapping) and culled ones as neither drawn
// nor skipped. Returns the counts for this view (views = 1).
RenderStats RasterizeTriangles(const ProjectedVertices& projected, const Faces& faces,
                               bool cull_back_faces, cv::Mat* mask);

// SilhouetteRenderer on the CPU: projection then RasterizeTriangles per view. Render may be called
// concurrently from several threads (scratch buffers are thread_local); each call is
// single-threaded.
class CpuRasterizer final : public SilhouetteRenderer {
 public:
  // Validates the options.
  static absl::StatusOr<std::unique_ptr<CpuRasterizer>> Create(
      const CpuRasterizerOptions& options = {});
  explicit CpuRasterizer(const CpuRasterizerOptions& options) : options_(options) {}

  using SilhouetteRenderer::Render;
  absl::Status Render(const Vertices& vertices, const Faces& faces,
                      const std::vector<Camera>& cameras, std::vector<cv::Mat>* masks,
                      RenderStats* stats) override;

  const CpuRasterizerOptions& options() const { return options_; }

 private:
  CpuRasterizerOptions options_;
};

}  // namespace scape
