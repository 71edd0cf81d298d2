#include "render/osmesa_renderer.h"

#define GL_GLEXT_PROTOTYPES 1
#include <GL/osmesa.h>
// osmesa.h includes GL/gl.h; glext.h declares the GL 3.2 entry point used by single_draw.
#include <GL/glext.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace scape {
namespace {

const char* DriverName(OsmesaDriver driver) {
  switch (driver) {
    case OsmesaDriver::kLlvmpipe:
      return "llvmpipe";
    case OsmesaDriver::kSoftpipe:
      return "softpipe";
    case OsmesaDriver::kFromEnvironment:
      break;
  }
  return "";
}

std::string EnvOr(const char* name, const char* fallback) {
  const char* v = std::getenv(name);
  return v != nullptr ? std::string(v) : std::string(fallback);
}

// Settings OSMesa reads once per process, at its first context, and the lock that serializes
// OSMesa's context and buffer bookkeeping (which keeps unlocked global lists in Mesa 22).
struct ProcessState {
  std::mutex mu;
  bool fixed = false;      // a context was created: GALLIUM_DRIVER / LP_NUM_THREADS are final
  std::string driver;      // GALLIUM_DRIVER as it was then ("" = unset: Mesa's default)
  std::string lp_threads;  // LP_NUM_THREADS as it was then ("" = unset)
  std::atomic<int> next_slot{0};
};

ProcessState& Process() {
  static ProcessState* state = new ProcessState();  // never destroyed: used by thread exits
  return *state;
}

// Applies (first call in the process) or checks (later calls) the process-wide settings.
absl::Status ApplyProcessSettings(const OsmesaRendererOptions& options) {
  ProcessState& p = Process();
  std::lock_guard<std::mutex> lock(p.mu);
  const std::string want_driver = DriverName(options.driver);
  const std::string want_threads =
      options.llvmpipe_threads >= 0 ? std::to_string(options.llvmpipe_threads) : "";
  if (!p.fixed) {
    if (!want_driver.empty()) setenv("GALLIUM_DRIVER", want_driver.c_str(), 1);
    if (!want_threads.empty()) setenv("LP_NUM_THREADS", want_threads.c_str(), 1);
    p.driver = EnvOr("GALLIUM_DRIVER", "");
    p.lp_threads = EnvOr("LP_NUM_THREADS", "");
    p.fixed = true;
    return absl::OkStatus();
  }
  if (!want_driver.empty() && want_driver != p.driver) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "osmesa: driver %s requested, but this process's OSMesa was started with "
        "GALLIUM_DRIVER='%s' (fixed by the first context; use one driver per process)",
        want_driver, p.driver));
  }
  if (!want_threads.empty() && want_threads != p.lp_threads) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "osmesa: llvmpipe_threads=%s requested, but this process's OSMesa was started with "
        "LP_NUM_THREADS='%s' (fixed by the first context)",
        want_threads, p.lp_threads));
  }
  return absl::OkStatus();
}

std::string ProcessSettingsText() {
  return absl::StrFormat("GALLIUM_DRIVER='%s', LP_NUM_THREADS='%s'", EnvOr("GALLIUM_DRIVER", ""),
                         EnvOr("LP_NUM_THREADS", ""));
}

int RoundUp(int x, int m) { return (x + m - 1) / m * m; }

// One thread's GL context, framebuffer and scratch buffers.
struct ThreadContext {
  OSMesaContext ctx = nullptr;
  // The OSMesa color buffer. OSMesa only writes it on glFlush/glFinish, which Render never calls
  // (it reads with glReadPixels), so it stays uninitialized and mostly uncommitted.
  std::unique_ptr<uint8_t[]> buffer;
  int buffer_width = 0, buffer_height = 0;
  // Distinct per thread: makes this thread's buffer size unique, since Mesa 22's OSMesa shares
  // one set of render targets among contexts bound to buffers of the same format and size.
  int slot = 0;
  int max_size = 0;  // largest viewport side
  bool multi_draw = false;
  std::string renderer, version;
  std::vector<ProjectedVertices> projected;
  std::vector<std::vector<GLuint>> filtered;
  std::vector<float> packed;

  ~ThreadContext() {
    if (ctx == nullptr) return;
    std::lock_guard<std::mutex> lock(Process().mu);
    if (OSMesaGetCurrentContext() == ctx) OSMesaMakeCurrent(nullptr, nullptr, 0, 0, 0);
    OSMesaDestroyContext(ctx);
  }
};

ThreadContext& Tls() {
  thread_local ThreadContext t;
  return t;
}

// Creates the context (first call on the thread), grows the framebuffer to at least
// width x height and makes it current.
absl::Status EnsureContext(ThreadContext& t, int width, int height) {
  bool bind = OSMesaGetCurrentContext() != t.ctx || t.ctx == nullptr;
  if (t.ctx == nullptr) {
    std::lock_guard<std::mutex> lock(Process().mu);
    t.ctx = OSMesaCreateContextExt(OSMESA_RGBA, /*depthBits=*/0, /*stencilBits=*/0,
                                   /*accumBits=*/0, nullptr);
    if (t.ctx == nullptr) {
      return absl::FailedPreconditionError(absl::StrCat(
          "osmesa: OSMesaCreateContextExt(OSMESA_RGBA, no depth/stencil/accum) returned null (",
          ProcessSettingsText(),
          "): Mesa could not create a software context; check that libOSMesa's Gallium driver "
          "(llvmpipe or softpipe) is installed and that GALLIUM_DRIVER names one of them (Mesa "
          "prints details to stderr)"));
    }
    t.slot = Process().next_slot.fetch_add(1);
  }
  // Sizes unique per thread (see ThreadContext::slot) and grown only, to keep rebinding rare.
  const int want_w = RoundUp(std::max(width, t.buffer_width - t.slot / 64), 64) + t.slot / 64;
  const int want_h = RoundUp(std::max(height, t.buffer_height - t.slot % 64), 64) + t.slot % 64;
  if (want_w != t.buffer_width || want_h != t.buffer_height || t.buffer == nullptr) {
    t.buffer.reset(new uint8_t[static_cast<size_t>(want_w) * want_h * 4]);
    t.buffer_width = want_w;
    t.buffer_height = want_h;
    bind = true;
  }
  if (bind) {
    std::lock_guard<std::mutex> lock(Process().mu);
    if (!OSMesaMakeCurrent(t.ctx, t.buffer.get(), GL_UNSIGNED_BYTE, t.buffer_width,
                           t.buffer_height)) {
      const int w = t.buffer_width, h = t.buffer_height;
      t.buffer_width = t.buffer_height = 0;
      return absl::InternalError(
          absl::StrFormat("osmesa: OSMesaMakeCurrent failed for a %dx%d RGBA8 buffer (%s)", w, h,
                          ProcessSettingsText()));
    }
  }
  if (t.renderer.empty()) {
    const auto str = [](GLenum name) {
      const GLubyte* s = glGetString(name);
      return s != nullptr ? std::string(reinterpret_cast<const char*>(s)) : std::string();
    };
    t.renderer = str(GL_RENDERER);
    t.version = str(GL_VERSION);
    int major = 0, minor = 0;
    std::sscanf(t.version.c_str(), "%d.%d", &major, &minor);
    t.multi_draw = major > 3 || (major == 3 && minor >= 2);
    GLint dims[2] = {0, 0};
    glGetIntegerv(GL_MAX_VIEWPORT_DIMS, dims);
    GLint osmesa_max = 0;
    OSMesaGetIntegerv(OSMESA_MAX_WIDTH, &osmesa_max);
    t.max_size = std::min({dims[0], dims[1], osmesa_max > 0 ? osmesa_max : dims[0], 8192});
    // Fixed state of silhouette rendering.
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_DITHER);
    glDisable(GL_LIGHTING);
    glDisable(GL_BLEND);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glEnableClientState(GL_VERTEX_ARRAY);
    glClearColor(0, 0, 0, 0);
    glColor4ub(255, 255, 255, 255);
    // Image rows are GL rows (v up in window coordinates): front faces, counter-clockwise seen
    // from outside and so counter-clockwise on screen with v down, are clockwise here.
    glFrontFace(GL_CW);
    glCullFace(GL_BACK);
    glMatrixMode(GL_MODELVIEW);
    glLoadIdentity();
    if (const GLenum err = glGetError(); err != GL_NO_ERROR) {
      return absl::InternalError(
          absl::StrFormat("osmesa: GL error 0x%04x setting up the context "
                          "(%s)",
                          err, t.renderer));
    }
  }
  return absl::OkStatus();
}

// Cell of one view in the framebuffer atlas.
struct Cell {
  int x = 0, y = 0, row = 0, column = 0;
};

}  // namespace

absl::Status OsmesaRendererOptions::Validate() const {
  if (driver != OsmesaDriver::kFromEnvironment && driver != OsmesaDriver::kLlvmpipe &&
      driver != OsmesaDriver::kSoftpipe) {
    return absl::InvalidArgumentError("osmesa options: driver: unknown value");
  }
  if (llvmpipe_threads < -1 || llvmpipe_threads > 32) {
    return absl::InvalidArgumentError(absl::StrCat(
        "osmesa options: llvmpipe_threads must be in [-1, 32] (got ", llvmpipe_threads, ")"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<OsmesaRenderer>> OsmesaRenderer::Create(
    const OsmesaRendererOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (absl::Status s = ApplyProcessSettings(options); !s.ok()) return s;
  ThreadContext& t = Tls();
  if (absl::Status s = EnsureContext(t, 64, 64); !s.ok()) return s;
  const std::string want = DriverName(options.driver);
  if (!want.empty() && !absl::StrContains(t.renderer, want)) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "osmesa: driver %s requested but the context runs '%s' (%s; the driver is fixed by the "
        "process's first OSMesa context)",
        want, t.renderer, ProcessSettingsText()));
  }
  std::unique_ptr<OsmesaRenderer> r(new OsmesaRenderer(options));
  r->gl_renderer_ = t.renderer;
  r->gl_version_ = t.version;
  return r;
}

absl::Status OsmesaRenderer::Render(const Vertices& vertices, const Faces& faces,
                                    const std::vector<Camera>& cameras, std::vector<cv::Mat>* masks,
                                    RenderStats* stats) {
  if (absl::Status s = ValidateRenderInput(vertices, faces, cameras, masks); !s.ok()) return s;
  PrepareMasks(cameras, masks);
  const int num_views = static_cast<int>(cameras.size());
  const int num_vertices = static_cast<int>(vertices.rows());
  const int num_faces = static_cast<int>(faces.rows());
  RenderStats total;
  total.views = num_views;
  if (num_views == 0) {
    if (stats != nullptr) *stats = total;
    return absl::OkStatus();
  }
  ThreadContext& t = Tls();
  // The context's limits are needed for the layout: make sure it exists first.
  if (absl::Status s = EnsureContext(t, 64, 64); !s.ok()) return s;

  // Project, and list the drawable faces of views where some vertex is not drawable.
  if (t.projected.size() < cameras.size()) t.projected.resize(cameras.size());
  if (t.filtered.size() < cameras.size()) t.filtered.resize(cameras.size());
  std::vector<const GLuint*> indices(num_views);
  std::vector<GLsizei> counts(num_views);
  for (int i = 0; i < num_views; ++i) {
    ProjectVertices(cameras[i], vertices, &t.projected[i]);
    const ProjectedVertices& pv = t.projected[i];
    if (pv.num_drawable == num_vertices) {
      // Non-negative ints (validated) read as GLuint.
      indices[i] = reinterpret_cast<const GLuint*>(faces.data());
      counts[i] = 3 * num_faces;
    } else {
      std::vector<GLuint>& list = t.filtered[i];
      list.clear();
      for (int f = 0; f < num_faces; ++f) {
        const int a = faces(f, 0), b = faces(f, 1), c = faces(f, 2);
        if (pv.drawable[a] && pv.drawable[b] && pv.drawable[c]) {
          list.insert(list.end(),
                      {static_cast<GLuint>(a), static_cast<GLuint>(b), static_cast<GLuint>(c)});
        } else {
          ++total.triangles_skipped;
        }
      }
      indices[i] = list.data();
      counts[i] = static_cast<GLsizei>(list.size());
    }
    total.triangles_drawn += counts[i] / 3;
  }

  // Shelf layout of the views in one framebuffer: left to right, a new shelf when a row is full.
  bool same_size = true;
  for (const Camera& c : cameras) {
    same_size = same_size && c.width == cameras[0].width && c.height == cameras[0].height;
  }
  std::vector<Cell> cells(num_views);
  int atlas_w = 0, atlas_h = 0, shelf_y = 0, shelf_h = 0, x = 0, row = 0, column = 0;
  for (int i = 0; i < num_views; ++i) {
    const int w = cameras[i].width, h = cameras[i].height;
    if (x > 0 && x + w > t.max_size) {
      shelf_y += shelf_h;
      x = shelf_h = column = 0;
      ++row;
    }
    cells[i] = {x, shelf_y, row, column++};
    x += w;
    shelf_h = std::max(shelf_h, h);
    atlas_w = std::max(atlas_w, x);
    atlas_h = std::max(atlas_h, shelf_y + shelf_h);
  }
  if (atlas_w > t.max_size || atlas_h > t.max_size) {
    return absl::InvalidArgumentError(
        absl::StrFormat("osmesa: %d views need a %dx%d framebuffer, over the %d px limit of %s",
                        num_views, atlas_w, atlas_h, t.max_size, t.renderer));
  }
  if (absl::Status s = EnsureContext(t, atlas_w, atlas_h); !s.ok()) return s;

  glDisable(GL_SCISSOR_TEST);
  glViewport(0, 0, atlas_w, atlas_h);
  glClear(GL_COLOR_BUFFER_BIT);
  glEnable(GL_SCISSOR_TEST);
  if (options_.cull_back_faces) {
    glEnable(GL_CULL_FACE);
  } else {
    glDisable(GL_CULL_FACE);
  }
  glMatrixMode(GL_PROJECTION);
  if (options_.single_draw && same_size && t.multi_draw) {
    // All views' vertices in one array as (u + column W, v, column); per shelf, one multi-draw
    // over the views of the shelf, each view confined to its cell by two clip planes in x:
    // x - W z + 0.5 >= 0 and W z + W - 0.5 - x >= 0 (eye coordinates = these coordinates).
    const int w = cameras[0].width, h = cameras[0].height;
    t.packed.resize(static_cast<size_t>(num_views) * num_vertices * 3);
    for (int i = 0; i < num_views; ++i) {
      const float* uv = t.projected[i].uv.data();
      float* out = t.packed.data() + static_cast<size_t>(i) * num_vertices * 3;
      const float dx = static_cast<float>(cells[i].column * w);
      const float dz = static_cast<float>(cells[i].column);
      for (int k = 0; k < num_vertices; ++k) {
        out[3 * k] = uv[2 * k] + dx;
        out[3 * k + 1] = uv[2 * k + 1];
        out[3 * k + 2] = dz;
      }
    }
    glVertexPointer(3, GL_FLOAT, 0, t.packed.data());
    glMatrixMode(GL_MODELVIEW);
    glLoadIdentity();
    const GLdouble left[4] = {1, 0, -static_cast<double>(w), 0.5};
    const GLdouble right[4] = {-1, 0, static_cast<double>(w), w - 0.5};
    glClipPlane(GL_CLIP_PLANE0, left);
    glClipPlane(GL_CLIP_PLANE1, right);
    glEnable(GL_CLIP_PLANE0);
    glEnable(GL_CLIP_PLANE1);
    std::vector<GLint> base(num_views);
    std::vector<const void*> ptrs(num_views);
    for (int i = 0; i < num_views; ++i) {
      base[i] = i * num_vertices;
      ptrs[i] = indices[i];
    }
    for (int first = 0; first < num_views;) {
      int last = first;
      while (last + 1 < num_views && cells[last + 1].row == cells[first].row) ++last;
      const int row_w = cells[last].x + w;
      const double depth = cells[last].column + 1.0;
      glMatrixMode(GL_PROJECTION);
      glLoadIdentity();
      glOrtho(-0.5, row_w - 0.5, -0.5, h - 0.5, -depth, depth);
      glViewport(0, cells[first].y, row_w, h);
      glScissor(0, cells[first].y, row_w, h);
      glMultiDrawElementsBaseVertex(GL_TRIANGLES, counts.data() + first, GL_UNSIGNED_INT,
                                    ptrs.data() + first, last - first + 1, base.data() + first);
      first = last + 1;
    }
    glDisable(GL_CLIP_PLANE0);
    glDisable(GL_CLIP_PLANE1);
  } else {
    for (int i = 0; i < num_views; ++i) {
      const int w = cameras[i].width, h = cameras[i].height;
      glMatrixMode(GL_PROJECTION);
      glLoadIdentity();
      glOrtho(-0.5, w - 0.5, -0.5, h - 0.5, -1, 1);
      glViewport(cells[i].x, cells[i].y, w, h);
      glScissor(cells[i].x, cells[i].y, w, h);
      if (counts[i] == 0) continue;
      glVertexPointer(2, GL_FLOAT, 0, t.projected[i].uv.data());
      glDrawElements(GL_TRIANGLES, counts[i], GL_UNSIGNED_INT, indices[i]);
    }
  }
  for (int i = 0; i < num_views; ++i) {
    cv::Mat& mask = (*masks)[i];
    glPixelStorei(GL_PACK_ROW_LENGTH, mask.isContinuous() ? 0 : static_cast<GLint>(mask.step));
    glReadPixels(cells[i].x, cells[i].y, mask.cols, mask.rows, GL_RED, GL_UNSIGNED_BYTE, mask.data);
  }
  glPixelStorei(GL_PACK_ROW_LENGTH, 0);
  if (const GLenum err = glGetError(); err != GL_NO_ERROR) {
    return absl::InternalError(absl::StrFormat(
        "osmesa: GL error 0x%04x while rendering %d views (%s)", err, num_views, t.renderer));
  }
  if (stats != nullptr) *stats = total;
  return absl::OkStatus();
}

}  // namespace scape
