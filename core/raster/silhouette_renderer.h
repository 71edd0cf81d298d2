#pragma once

// Silhouette rendering for the fitter (seed: scape-shape-and-pose-from-images §5, "render
// silhouettes of each hypothesis"). The fitter reaches rendering only through SilhouetteRenderer,
// so core tests use the CPU rasterizer (core/raster/cpu_rasterizer.h) and the OSMesa backend
// (render/osmesa_renderer.h) lives outside core (DESIGN.md).
//
// Rasterization convention shared by every backend:
//  - Vertices are projected on the CPU with the full camera model of core/camera/camera.h
//    (distortion included) by ProjectVertices below; triangles are then filled in 2D.
//  - Pixel (0, 0)'s centre is at (u, v) = (0, 0), rows go down. A pixel is foreground when its
//    centre lies inside a projected triangle (ties on edges broken by a consistent top-left-style
//    rule, so pixels on an edge shared by two triangles are never lost).
//  - No depth test: the silhouette is the union of the filled triangles. For a closed mesh this is
//    the same with or without back-face culling (faces are counter-clockwise seen from outside).
//  - A triangle with a vertex that is not drawable (depth z <= kMinRenderDepth, i.e. behind or on
//    the camera plane, or a non-finite projection) is skipped, never drawn wrongly; the rest of the
//    mesh is still rendered. Render reports how many were skipped in RenderStats.

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "absl/status/status.h"
#include "core/camera/camera.h"
#include "core/geometry/mesh.h"

namespace scape {

// Vertices with a camera depth at or below this (metres) are not drawable.
inline constexpr double kMinRenderDepth = 1e-6;
// Largest accepted image side, pixels.
inline constexpr int kMaxRenderImageSize = 16384;

// What the last Render call did, summed over its views.
struct RenderStats {
  int views = 0;
  // Triangles sent to the rasterizer: after culling for the CPU rasterizer, before it for GL
  // (which culls internally).
  int64_t triangles_drawn = 0;
  int64_t triangles_skipped = 0;  // triangles with a non-drawable vertex (behind the camera)
};

// Renders binary silhouettes of a triangle mesh into calibrated cameras.
class SilhouetteRenderer {
 public:
  virtual ~SilhouetteRenderer() = default;

  // Renders the silhouette of the mesh (vertices #V by 3, world frame, metres; faces #F by 3,
  // indices into vertices) into every camera. On success `masks` holds one CV_8UC1 image per
  // camera, cameras[i].height rows by cameras[i].width columns, 255 = foreground, 0 = background.
  // Masks already of the right size and type are overwritten in place (pass the same vector again
  // to reuse the buffers); others are reallocated. `stats` (may be null) receives counts summed
  // over the views. Errors (InvalidArgument): null masks, a face index out of range, non-finite
  // vertices, a camera with a size outside [1, kMaxRenderImageSize], non-finite parameters or
  // fx, fy <= 0; backends add their own (OSMesa context failures).
  // Thread-safety: both backends in this project allow concurrent calls on one instance from
  // several threads (each thread uses its own scratch buffers / GL context).
  virtual absl::Status Render(const Vertices& vertices, const Faces& faces,
                              const std::vector<Camera>& cameras, std::vector<cv::Mat>* masks,
                              RenderStats* stats) = 0;

  // Render without statistics. (Subclasses add `using SilhouetteRenderer::Render;`.)
  absl::Status Render(const Vertices& vertices, const Faces& faces,
                      const std::vector<Camera>& cameras, std::vector<cv::Mat>* masks) {
    return Render(vertices, faces, cameras, masks, nullptr);
  }
};

// Projected vertices of one view.
struct ProjectedVertices {
  // Pixel coordinates (u, v) per vertex, #V by 2 (float, as the rasterizers consume them).
  Eigen::Matrix<float, Eigen::Dynamic, 2, Eigen::RowMajor> uv;
  // 1 when the vertex can be drawn (z > kMinRenderDepth and a finite projection), else 0; #V.
  std::vector<uint8_t> drawable;
  // Number of drawable vertices.
  int num_drawable = 0;
};

// Projects every vertex (#V by 3, world, metres) into the camera with the formula of
// core/camera/camera.h (cam_from_world, 5-coefficient distortion, skew), vectorised; reuses `out`'s
// buffers. Non-drawable vertices get uv = (0, 0).
// (Defined in core/raster/cpu_rasterizer.cc with the CPU backend.)
void ProjectVertices(const Camera& camera, const Vertices& vertices, ProjectedVertices* out);

// Checks the arguments of SilhouetteRenderer::Render as documented there (InvalidArgument naming
// the face, vertex or camera). (Defined in core/raster/cpu_rasterizer.cc.)
absl::Status ValidateRenderInput(const Vertices& vertices, const Faces& faces,
                                 const std::vector<Camera>& cameras,
                                 const std::vector<cv::Mat>* masks);

// Makes masks->at(i) a CV_8UC1 cameras[i].height by cameras[i].width image (kept when already so),
// filled with 0. (Defined in core/raster/cpu_rasterizer.cc.)
void PrepareMasks(const std::vector<Camera>& cameras, std::vector<cv::Mat>* masks);

}  // namespace scape
