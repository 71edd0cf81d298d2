// `scape bench eval [--model M.scape] [--views N --width W --height H --threads T
// --low-detail-faces F --seconds S] [--out J.json]`: hypotheses per second (synthesis, rendering of
// every view and the Chamfer cost) at full and low detail and at ½ and ¼ resolution; figures on
// stderr, JSON on stdout and in --out.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/camera/rig_transforms.h"
#include "core/databases/procedural_body.h"
#include "core/fit/hypothesis_evaluator.h"
#include "core/raster/cpu_rasterizer.h"
#include "core/util/progress.h"
#include "core/util/status_macros.h"
#include "proto/model_io.h"
#include "tools/command.h"

namespace scape::tools {
namespace {

using nlohmann::json;

struct BenchEvalArgs {
  std::string model = "out/default.scape", out = "out/bench/bench_eval.json";
  int views = 4, width = 320, height = 240, threads = 2, low_detail_faces = 4000;
  double seconds = 3.0;
};

// `scape bench eval`: observations rendered from a procedural-generator body (not from the model),
// then random hypotheses around the mean body evaluated on `threads` threads for `seconds` per
// configuration (full and low-detail mesh at full resolution, low detail at ½ and ¼).
absl::StatusOr<json> BenchEval(const std::string& model_path, int views, int width, int height,
                               int threads, int low_detail_faces, double seconds) {
  if (views < 1 || width < 16 || height < 16 || threads < 1 || !(seconds > 0))
    return absl::InvalidArgumentError(
        "bench eval: views, size, threads and seconds must be positive");
  SCAPE_ASSIGN_OR_RETURN(ScapeModel loaded, LoadModel(model_path));
  auto model = std::make_shared<const ScapeModel>(std::move(loaded));
  const CameraRig rig =
      MakeRingRig(views, 3.0, 1.0, Eigen::Vector3d(0, 0, 0.9), width, height, 55.0);
  SCAPE_ASSIGN_OR_RETURN(std::shared_ptr<SilhouetteRenderer> renderer, CpuRasterizer::Create());
  HypothesisEvaluatorOptions eo;
  eo.low_detail_faces = low_detail_faces;
  SCAPE_ASSIGN_OR_RETURN(auto evaluator, HypothesisEvaluator::Create(model, rig, renderer, eo));

  // The observed person: a generated subject in a walking pose, rendered into the rig.
  ProceduralBodyOptions po;
  SCAPE_ASSIGN_OR_RETURN(auto gen, ProceduralBodyGenerator::Create(po));
  std::mt19937_64 rng(11);
  const ProceduralSubject subject = gen.MakeSubject(gen.SampleFactors(rng));
  const Vertices person = gen.Pose(subject, gen.SamplePose(43, rng));
  std::vector<cv::Mat> observed;
  SCAPE_RETURN_IF_ERROR(
      renderer->Render(person, gen.Template().template_mesh.faces, rig.cameras, &observed));
  SCAPE_RETURN_IF_ERROR(evaluator->SetObservations(observed));

  // Hypotheses: the mean body with pose, shape and position noise.
  constexpr int kHypotheses = 256;
  std::vector<BodyParams> hyps(kHypotheses);
  std::normal_distribution<double> n01;
  const int dofs = model->skeleton.NumPoseDofs();
  for (auto& p : hyps) {
    p.body_pose = Eigen::VectorXd(dofs);
    for (int d = 0; d < dofs; ++d) p.body_pose[d] = 0.15 * n01(rng);
    model->skeleton.ClampToLimits(&p.body_pose);
    p.betas = Eigen::VectorXd(std::min(model->NumBetas(), 10));
    for (int b = 0; b < p.betas.size(); ++b) p.betas[b] = n01(rng);
    p.transl = Eigen::Vector3d(0.03 * n01(rng), 0.03 * n01(rng), 0.01 * n01(rng));
    p.global_orient = Eigen::Vector3d(0, 0, 0.1 * n01(rng));
  }

  struct Config {
    const char* mesh;
    int level;
  };
  const Config configs[] = {{"full", 0}, {"low_detail", 0}, {"low_detail", 1}, {"low_detail", 2}};
  json results = json::array();
  ProgressDisplay progress("bench eval", "runs", 2 * static_cast<int64_t>(std::size(configs)));
  int64_t runs = 0;
  for (const Config& c : configs) {
    const EvaluationLevel level{c.level, std::string(c.mesh) == "low_detail"};
    for (int nthreads : {1, threads}) {
      progress.Update(runs++);
      std::vector<EvaluationTiming> timing(nthreads);
      std::vector<absl::Status> status(nthreads);
      const auto t0 = std::chrono::steady_clock::now();
      const auto deadline = t0 + std::chrono::duration<double>(seconds);
      std::vector<std::thread> pool;
      for (int t = 0; t < nthreads; ++t) {
        pool.emplace_back([&, t] {
          for (int i = t; std::chrono::steady_clock::now() < deadline; i += nthreads) {
            auto cost = evaluator->Evaluate(hyps[i % kHypotheses], level, nullptr, &timing[t]);
            if (!cost.ok()) {
              status[t] = cost.status();
              return;
            }
          }
        });
      }
      for (auto& th : pool) th.join();
      const double wall =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      for (const auto& st : status) SCAPE_RETURN_IF_ERROR(st);
      EvaluationTiming sum;
      for (const auto& tm : timing) sum.Add(tm);
      const double n = static_cast<double>(std::max<int64_t>(1, sum.evaluations));
      const int w = rig.cameras[0].Scaled(std::ldexp(1.0, -c.level)).width;
      const int h = rig.cameras[0].Scaled(std::ldexp(1.0, -c.level)).height;
      json r = {{"mesh", c.mesh},
                {"faces", level.low_detail ? evaluator->low_detail()->faces.rows()
                                           : model->template_mesh.faces.rows()},
                {"views", views},
                {"resolution", {w, h}},
                {"threads", nthreads},
                {"evaluations", sum.evaluations},
                {"evaluations_per_second", sum.evaluations / wall},
                {"ms_per_evaluation_per_thread",
                 {{"synthesis", 1e3 * sum.synthesis / n},
                  {"low_detail", 1e3 * sum.low_detail / n},
                  {"render", 1e3 * sum.render / n},
                  {"distance_transform", 1e3 * sum.distance / n},
                  {"cost", 1e3 * sum.cost / n}}}};
      std::fprintf(stderr,
                   "%-10s %3dx%-3d %d thread%s: %7.1f evaluations/s  (per evaluation: synthesis "
                   "%.2f ms, render %.2f, distance %.2f, cost %.2f)\n",
                   c.mesh, w, h, nthreads, nthreads == 1 ? " " : "s", sum.evaluations / wall,
                   1e3 * sum.synthesis / n, 1e3 * (sum.render + sum.low_detail) / n,
                   1e3 * sum.distance / n, 1e3 * sum.cost / n);
      results.push_back(r);
      if (threads == 1) break;
    }
  }
  double full_two = 0;
  for (const auto& r : results)
    if (r["mesh"] == "full" && r["threads"] == threads) full_two = r["evaluations_per_second"];
  return json{{"benchmark", "eval"},
              {"model", model_path},
              {"vertices", model->NumVertices()},
              {"evaluations_per_second", full_two},
              {"results", results}};
}

int RunBenchEval(const BenchEvalArgs& a) {
  auto out =
      BenchEval(a.model, a.views, a.width, a.height, a.threads, a.low_detail_faces, a.seconds);
  if (!out.ok()) return Fail(out.status());
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(a.out).parent_path(), ec);
  if (auto st = WriteJsonFile(a.out, *out); !st.ok()) return Fail(st);
  std::cout << out->dump(2) << "\n";
  return 0;
}

}  // namespace

Command AddBenchEvalCommand(CLI::App& bench) {
  auto a = std::make_shared<BenchEvalArgs>();
  CLI::App* eval = bench.add_subcommand(
      "eval", "hypotheses per second: synthesis + rendering of every view + Chamfer cost");
  eval->add_option("--model", a->model, "model file (.scape)")->capture_default_str();
  eval->add_option("--views", a->views, "cameras on a ring")->capture_default_str();
  eval->add_option("--width", a->width, "image width, pixels")->capture_default_str();
  eval->add_option("--height", a->height, "image height, pixels")->capture_default_str();
  eval->add_option("--threads", a->threads, "evaluating threads")->capture_default_str();
  eval->add_option("--low-detail-faces", a->low_detail_faces, "faces of the low-detail mesh")
      ->capture_default_str();
  eval->add_option("--seconds", a->seconds, "time per configuration")->capture_default_str();
  eval->add_option("--out", a->out, "JSON to write")->capture_default_str();
  Command c;
  c.app = eval;
  c.run = [a] { return RunBenchEval(*a); };
  return c;
}

}  // namespace scape::tools
