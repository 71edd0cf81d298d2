// Synthesis of a 12,502-vertex / 25,000-triangle tube model (issue: foundation §5).
//   build/bench/synthesis_bench --benchmark_out=synthesis.json --benchmark_out_format=json
// Arguments: precision (0 double, 1 float), ordering (0 AMD, 1 METIS), step. With step 0 every
// call has a new pose and new betas (16 bodies in turn); with step 1 each call moves one joint
// angle of one body by ±0.05 rad, betas held, as the fit's local refinement and tracking do.
#include <memory>
#include <random>

#include <benchmark/benchmark.h>

#include "core/body/synthesizer.h"
#include "core/databases/tube_model.h"

namespace {

std::shared_ptr<const scape::ScapeModel> BenchModel() {
  static std::shared_ptr<const scape::ScapeModel> model = [] {
    scape::TubeModelOptions
        o;  // defaults: 125 rings x 100 segments = 12,502 vertices, 25,000 faces
    o.parts = 15;
    return std::make_shared<const scape::ScapeModel>(scape::MakeTubeModel(o).value());
  }();
  return model;
}

void BM_Synthesize(benchmark::State& state) {
  scape::SynthesizerOptions opts;
  opts.precision =
      state.range(0) == 0 ? scape::SynthesisPrecision::kDouble : scape::SynthesisPrecision::kFloat;
  opts.ordering = static_cast<scape::FillOrdering>(state.range(1));
  auto model = BenchModel();
  auto synth = scape::Synthesizer::Create(model, opts).value();
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n01;
  constexpr int kVariants = 16;
  std::vector<scape::BodyParams> params(kVariants);
  for (auto& p : params) {
    p.body_pose.resize(model->skeleton.NumPoseDofs());
    for (int i = 0; i < p.body_pose.size(); ++i) p.body_pose[i] = 0.3 * n01(rng);
    p.betas.resize(model->NumBetas());
    for (int i = 0; i < p.betas.size(); ++i) p.betas[i] = n01(rng);
    p.global_orient = Eigen::Vector3d(0.1 * n01(rng), 0.1 * n01(rng), n01(rng));
  }
  scape::BodyMesh out;
  int i = 0;
  const bool step = state.range(2) != 0;
  const int dofs = static_cast<int>(params[0].body_pose.size());
  for (auto _ : state) {
    if (step) {
      scape::BodyParams p = params[0];
      p.body_pose[(i / 2) % dofs] += (i % 2 == 0) ? 0.05 : -0.05;
      ++i;
      benchmark::DoNotOptimize(synth->Synthesize(p, &out));
    } else {
      benchmark::DoNotOptimize(synth->Synthesize(params[i++ % kVariants], &out));
    }
    benchmark::ClobberMemory();
  }
  state.counters["vertices"] = model->NumVertices();
  state.counters["faces"] = model->NumFaces();
  state.counters["factor_nnz"] = static_cast<double>(synth->FactorNonZeros());
  state.counters["meshes_per_second"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

}  // namespace

BENCHMARK(BM_Synthesize)
    ->ArgNames({"float", "ordering", "step"})
    ->ArgsProduct({{0, 1}, {0, 1}, {0, 1}})
    ->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
