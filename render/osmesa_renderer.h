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
// Defaults (GALLIUM_DRIVER=llvmpipe, LP_NUM_THREADS=0: rasterize in the calling thread, since the
// fitter already runs one worker per core; back-face culling on; one draw per view) were chosen by
// bench/render_bench (docs/tuning.md). The CPU rasterizer is the faster production choice; this
// backend is the GL reference and the route to GPU backends.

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
