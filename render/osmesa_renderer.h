#pragma once

// Silhouettes rendered with OSMesa (Mesa's off-screen GL, software rasterizers llvmpipe or
// softpipe), an implementation of core's SilhouetteRenderer (core/raster/silhouette_renderer.h).
//
// Vertices are projected on the CPU with the full camera model (ProjectVertices, distortion
// included: the same float coordinates the CPU rasterizer uses); GL only fills the 2D triangles
// with legacy fixed-function GL: an orthographic projection glOrtho(-0.5, W - 0.5, -0.5, H - 0.5)
// maps pixel centres (u, v) to GL's pixel centres with image row v stored as GL row v, so
// glReadPixels returns rows top to bottom without a flip; front faces are then clockwise in GL's
// window coordinates. No depth buffer, no depth test. All views of a call share one RGBA
// framebuffer (an atlas of cells, one per view), read back once per view with glReadPixels(GL_RED).
// Triangles with a vertex behind the camera are left out of the index list of that view.
//
// Contexts: one OSMesa context per calling thread, created on the thread's first Render and kept
// (thread_local) until the thread exits; the atlas buffer is reused and grown as needed. Render may
// be called concurrently on one instance from several threads.
//
// Process-wide choices: OSMesa creates its driver screen once per process, so the Gallium driver
// (GALLIUM_DRIVER) and llvmpipe's thread count (LP_NUM_THREADS) are fixed by the first context
// created in the process. Create() sets those environment variables when it creates the process's
// first context and afterwards refuses (FailedPrecondition) options asking for different ones.
//
// Watertightness: llvmpipe's fill rule is exact (fixed point, top-left), so with or without
// culling its masks differ from the CPU rasterizer's only on boundary pixels. softpipe is not
// watertight: with culling it leaves occasional 1-px pinholes where front faces meet (without
// culling the back faces cover them).
//
// Measurements (bench/render_bench.cc; 2 shared cores of an AMD EPYC 2.1 GHz, Mesa 22.3.6,
// Release; a UV sphere about 80 px across at 320x240, 4 distorted views per call, time per view:
// CPU time of the calling thread, wall time in parentheses). The machine was shared with other
// builds and benchmarks (load 2-4 on 2 cores), so figures vary by up to 3x between runs; the
// ranking did not change in any run.
//   build/bench/render_bench --osmesa_driver=llvmpipe --lp_threads=0   (and =1, =2, softpipe)
//
//   configuration (ms per view)        25.6k tri      25.6k tri      6.4k tri      6.4k tri
//                                      320x240        640x480        320x240       640x480
//   CPU rasterizer, culling            0.30 (0.44)    0.56 (0.84)    0.11 (0.17)   0.20 (0.31)
//   CPU rasterizer, no culling         0.53           1.23           0.24          0.52
//   CPU rasterizer since it counts coverage edge by edge (later, on an unloaded machine; culling
//   or not, the same):                 0.21           0.25           0.064         0.10
//   llvmpipe 0 threads, culling        1.24 (1.90)    1.88 (2.87)    0.44 (0.67)   0.74 (1.11)
//     same, single draw                1.27 (1.90)    1.88 (2.81)    0.45 (0.64)   0.76 (1.15)
//     same, no culling                 9.7  (14.5)    10.7 (16.0)    0.83 (1.26)   1.50 (2.28)
//   llvmpipe 1 thread, culling         wall 4.8       wall 5.8       wall 0.70     wall 1.11
//   llvmpipe 2 threads, culling        wall 6.3       wall 8.5       wall 1.05     wall 1.53
//   softpipe, culling                  7.9  (11.9)    9.7  (14.4)    2.6  (3.9)    4.1  (6.1)
//   softpipe, no culling               5.7  (7.3)     13.7           2.0           6.5
// Projection of the 12.8k vertices (shared by all backends, included above): 0.013 ms per view.
//
// Chosen default, by these measurements: llvmpipe, LP_NUM_THREADS=0 (rasterize in the calling
// thread: no hand-off to rasterizer threads, and the fitter already runs one worker per core),
// culling on (7x faster than without at 25.6k triangles), one draw per view (single draw gains
// nothing measurable). The CPU rasterizer (core/raster/cpu_rasterizer.h) is still 3-4x faster than
// the best OSMesa configuration for this load and is the better production choice at 320x240;
// this backend is the GL reference and the route to GPU backends.

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/raster/silhouette_renderer.h"

namespace scape {

// Which Gallium software driver OSMesa should use (process-wide, see above).
enum class OsmesaDriver {
  kFromEnvironment,  // leave GALLIUM_DRIVER as the environment has it (Mesa's default: llvmpipe)
  kLlvmpipe,         // LLVM-compiled rasterizer, multi-threaded (LP_NUM_THREADS)
  kSoftpipe,         // the reference rasterizer, single-threaded
};

struct OsmesaRendererOptions {
  // Gallium driver, fixed for the process by the first context.
  OsmesaDriver driver = OsmesaDriver::kLlvmpipe;
  // llvmpipe rasterizer threads per context (LP_NUM_THREADS; 0 = rasterize in the calling
  // thread), fixed for the process by the first context; -1 leaves the environment's value
  // (Mesa's default: one per core). Ignored by softpipe. Range [-1, 32].
  int llvmpipe_threads = 0;
  // Enable GL back-face culling (front faces are counter-clockwise seen from outside). A closed
  // mesh's silhouette does not change.
  bool cull_back_faces = true;
  // Draw all views of a call with one glMultiDrawElementsBaseVertex, cells separated by user clip
  // planes, when the cameras share one image size (else one draw per view); false: one
  // glDrawElements per view with its own viewport and scissor.
  bool single_draw = false;

  // OK, or InvalidArgument naming the field out of range.
  absl::Status Validate() const;
};

// SilhouetteRenderer on OSMesa. See the file comment for contexts, threads and conventions.
class OsmesaRenderer final : public SilhouetteRenderer {
 public:
  // Validates the options, applies the process-wide driver settings and creates the calling
  // thread's context to check that OSMesa works: errors name the cause (context creation or
  // make-current failure with the driver and buffer size; the driver actually running when it is
  // not the requested one; a process already fixed to other settings).
  static absl::StatusOr<std::unique_ptr<OsmesaRenderer>> Create(
      const OsmesaRendererOptions& options = {});

  using SilhouetteRenderer::Render;
  // As SilhouetteRenderer::Render; adds Internal errors for OSMesa or GL failures.
  absl::Status Render(const Vertices& vertices, const Faces& faces,
                      const std::vector<Camera>& cameras, std::vector<cv::Mat>* masks,
                      RenderStats* stats) override;

  const OsmesaRendererOptions& options() const { return options_; }
  // GL_RENDERER and GL_VERSION of the context Create made, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)".
  const std::string& gl_renderer() const { return gl_renderer_; }
  const std::string& gl_version() const { return gl_version_; }

 private:
  explicit OsmesaRenderer(const OsmesaRendererOptions& options) : options_(options) {}

  OsmesaRendererOptions options_;
  std::string gl_renderer_;
  std::string gl_version_;
};

}  // namespace scape
