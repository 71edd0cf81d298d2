// Silhouette rendering: time per view against triangle count and resolution, for the CPU
// rasterizer (core) and OSMesa configurations (issue: OSMesa renderer).
//   build/bench/render_bench --osmesa_driver=llvmpipe --lp_threads=0
//   build/bench/render_bench --osmesa_driver=softpipe --benchmark_filter=Osmesa
// OSMesa's driver and llvmpipe's thread count are fixed per process (see
// render/osmesa_renderer.h), so each (driver, threads) pair is one run of this program; the flags
// are read before Google Benchmark's own. Arguments: tri (triangles: 6400 or 25600), width (320
// for 320x240, 640 for 640x480), views per call, cull (0/1) and, for OSMesa, single (one draw for
// all views). The counter per_view is the wall time per view (so "1.5m" = 1.5 ms).
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <Eigen/Geometry>

#include "core/camera/camera.h"
#include "core/raster/cpu_rasterizer.h"
#include "core/geometry/mesh.h"
#include "core/geometry/primitives.h"
#include "render/osmesa_renderer.h"

namespace {

scape::OsmesaRendererOptions g_osmesa;  // driver and threads from the command line

const scape::TriMesh& Mesh(int triangles) {
  static const scape::TriMesh small = scape::UvSphere(Eigen::Vector3d::Zero(), 0.5, 80, 41);
  static const scape::TriMesh large = scape::UvSphere(Eigen::Vector3d::Zero(), 0.5, 160, 81);
  return triangles <= 6400 ? small : large;
}

// `views` distorted cameras around the sphere; 320x240 with f = 270 px (the sphere is about 80 px
// across), or scaled to 640x480.
std::vector<scape::Camera> Cameras(int width, int views) {
  std::vector<scape::Camera> cams;
  for (int k = 0; k < views; ++k) {
    const double a = 2 * M_PI * k / views;
    const Eigen::Vector3d position(3.4 * std::cos(a), 3.4 * std::sin(a), 0.4);
    const Eigen::Vector3d forward = (-position).normalized();
    const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
    scape::Camera c;
    c.width = 320;
    c.height = 240;
    c.K << 270, 0, 159.5, 0, 270, 119.5, 0, 0, 1;
    c.dist << -0.2, 0.05, 0.001, -0.001, 0;
    Eigen::Matrix3d& R = c.cam_from_world.rotation;
    R.row(0) = right.transpose();
    R.row(1) = forward.cross(right).transpose();
    R.row(2) = forward.transpose();
    c.cam_from_world.translation = -R * position;
    cams.push_back(width == 320 ? c : c.Scaled(width / 320.0));
  }
  return cams;
}

void Report(benchmark::State& state, int views, int triangles) {
  state.counters["per_view"] = benchmark::Counter(
      views, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["triangles"] = triangles;
}

void BM_CpuRasterizer(benchmark::State& state) {
  const scape::TriMesh& mesh = Mesh(static_cast<int>(state.range(0)));
  const std::vector<scape::Camera> cams =
      Cameras(static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
  scape::CpuRasterizer rasterizer(
      scape::CpuRasterizerOptions{.cull_back_faces = state.range(3) != 0});
  std::vector<cv::Mat> masks;
  for (auto _ : state) {
    if (!rasterizer.Render(mesh.vertices, mesh.faces, cams, &masks).ok()) {
      state.SkipWithError("render failed");
      break;
    }
    benchmark::DoNotOptimize(masks[0].data);
  }
  Report(state, static_cast<int>(cams.size()), mesh.NumFaces());
}

void BM_Osmesa(benchmark::State& state) {
  const scape::TriMesh& mesh = Mesh(static_cast<int>(state.range(0)));
  const std::vector<scape::Camera> cams =
      Cameras(static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
  scape::OsmesaRendererOptions o = g_osmesa;
  o.cull_back_faces = state.range(3) != 0;
  o.single_draw = state.range(4) != 0;
  auto renderer = scape::OsmesaRenderer::Create(o);
  if (!renderer.ok()) {
    state.SkipWithError(std::string(renderer.status().message()).c_str());
    return;
  }
  std::vector<cv::Mat> masks;
  for (auto _ : state) {
    if (!(*renderer)->Render(mesh.vertices, mesh.faces, cams, &masks).ok()) {
      state.SkipWithError("render failed");
      break;
    }
    benchmark::DoNotOptimize(masks[0].data);
  }
  Report(state, static_cast<int>(cams.size()), mesh.NumFaces());
  state.SetLabel((*renderer)->gl_renderer() + " LP_NUM_THREADS=" +
                 (std::getenv("LP_NUM_THREADS") ? std::getenv("LP_NUM_THREADS") : "unset"));
}

// Projection alone (12.8k vertices, one view): the part both backends share.
void BM_ProjectVertices(benchmark::State& state) {
  const scape::TriMesh& mesh = Mesh(25600);
  const scape::Camera cam = Cameras(320, 1)[0];
  scape::ProjectedVertices pv;
  for (auto _ : state) {
    scape::ProjectVertices(cam, mesh.vertices, &pv);
    benchmark::DoNotOptimize(pv.uv.data());
  }
  state.counters["vertices"] = mesh.NumVertices();
}

}  // namespace

BENCHMARK(BM_ProjectVertices)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CpuRasterizer)
    ->ArgNames({"tri", "width", "views", "cull"})
    ->ArgsProduct({{6400, 25600}, {320, 640}, {1, 4}, {0, 1}})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Osmesa)
    ->ArgNames({"tri", "width", "views", "cull", "single"})
    ->ArgsProduct({{6400, 25600}, {320, 640}, {1, 4}, {0, 1}, {0, 1}})
    ->Unit(benchmark::kMicrosecond);

int main(int argc, char** argv) {
  // --osmesa_driver=llvmpipe|softpipe|env and --lp_threads=N (-1: environment), then Google
  // Benchmark's flags.
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind("--osmesa_driver=", 0) == 0) {
      const std::string d = a.substr(16);
      g_osmesa.driver = d == "softpipe"   ? scape::OsmesaDriver::kSoftpipe
                        : d == "llvmpipe" ? scape::OsmesaDriver::kLlvmpipe
                                          : scape::OsmesaDriver::kFromEnvironment;
    } else if (a.rfind("--lp_threads=", 0) == 0) {
      g_osmesa.llvmpipe_threads = std::atoi(a.c_str() + 13);
    } else {
      rest.push_back(argv[i]);
    }
  }
  int n = static_cast<int>(rest.size());
  benchmark::Initialize(&n, rest.data());
  if (benchmark::ReportUnrecognizedArguments(n, rest.data())) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
