// `scape`: the offline tool. Subcommands:
//   scape tube-model --out M.scape        writes a tube test model (any mesh size)
//   scape info --model M.scape            prints the model's sizes, skeleton and metadata as JSON
//   scape synthesize --model M.scape ...  synthesizes one body, writes the mesh, prints JSON
//   scape database --source S --out DIR   writes a procedural or MakeHuman body database
//   scape learn --out M.scape ...         learns a SCAPE model from a database, writes a JSON
//   report scape preview --mesh F ... --out P.png  flat-shaded views of meshes, for looking at them
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <numbers>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/body/synthesizer.h"
#include "core/camera/rig_io.h"
#include "core/databases/database.h"
#include "core/databases/makehuman.h"
#include "core/databases/procedural_body.h"
#include "core/databases/tube_model.h"
#include "core/fit/hypothesis_evaluator.h"
#include "core/geometry/mesh_io.h"
#include "core/geometry/mesh_preview.h"
#include "core/learn/scape_learner.h"
#include "core/raster/cpu_rasterizer.h"
#include "core/util/json.h"
#include "core/util/status_macros.h"
#include "proto/model_io.h"
#include "tools/command.h"

namespace {

using nlohmann::json;

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "scape: error: %s\n", std::string(status.message()).c_str());
  return status.code() == absl::StatusCode::kInvalidArgument ? 2 : 1;
}

json JointsJson(const scape::Skeleton& skel,
                const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& joints) {
  json out = json::object();
  for (int j = 0; j < skel.NumJoints(); ++j)
    out[skel.joint(j).name] = {joints(j, 0), joints(j, 1), joints(j, 2)};
  return out;
}

// Where a database comes from: a folder, the procedural generator or a MakeHuman data folder.
struct DatabaseSource {
  std::string folder;                 // --database
  std::string source = "procedural";  // --source procedural | makehuman
  std::string makehuman;              // --makehuman-data
  int poses = 0;     // 0: the generator's default
  int subjects = 0;  // 0: the generator's default
  uint64_t seed = 1;

  void AddOptions(CLI::App* app) {
    app->add_option("--database", folder, "database folder (database.json and meshes)");
    app->add_option("--source", source, "generator when no --database: procedural or makehuman")
        ->capture_default_str();
    app->add_option("--makehuman-data", makehuman,
                    "MakeHuman data folder (3dobjs, targets, rigs, poses), for --source makehuman")
        ->capture_default_str();
    app->add_option("--poses", poses,
                    "pose-set size of a generated database (0: default, procedural 80, MakeHuman "
                    "320)");
    app->add_option("--subjects", subjects, "shape-set size of a generated database (0: default)");
    app->add_option("--seed", seed, "random seed of a generated database")->capture_default_str();
  }

  absl::StatusOr<scape::Database> Load() const {
    if (!folder.empty()) return scape::ReadDatabase(folder);
    if (source == "procedural") {
      scape::ProceduralBodyOptions o;
      if (poses != 0) o.pose_count = poses;
      if (subjects > 0) o.shape_subjects = subjects;
      o.seed = seed;
      return scape::MakeProceduralDatabase(o);
    }
    if (source == "makehuman") {
      if (makehuman.empty())
        return absl::InvalidArgumentError("--source makehuman needs --makehuman-data DIR");
      scape::MakeHumanOptions o;
      o.data_dir = makehuman;
      if (poses != 0) o.pose_count = poses;
      if (subjects > 0) o.shape_subjects = subjects;
      o.seed = seed;
      return scape::MakeMakeHumanDatabase(o);
    }
    return absl::InvalidArgumentError(
        absl::StrCat("--source: \"", source, "\" is not a generator (procedural or makehuman)"));
  }
};

json ReportJson(const scape::LearnReport& r, const std::string& model_path) {
  json steps = json::object();
  for (const auto& [name, s] : r.step_seconds) steps[name] = s;
  json by_k = json::array();
  for (size_t k = 0; k < r.shape_error_by_components_mm.size(); ++k)
    by_k.push_back({{"components", k + 1},
                    {"vertex_error_mm", r.shape_error_by_components_mm[k]},
                    {"heldout_coefficient_rms", k < r.heldout_shape_coefficient_rms.size()
                                                    ? json(r.heldout_shape_coefficient_rms[k])
                                                    : json(nullptr)}});
  json per_pose = json::array();
  for (const auto& e : r.heldout_pose_errors) {
    per_pose.push_back({{"pose", e.pose},
                        {"scape_mm", e.scape_mm},
                        {"rigid_mm", e.rigid_mm},
                        {"skinning_mm", e.skinning_mm < 0 ? json(nullptr) : json(e.skinning_mm)}});
  }
  return json{
      {"model", model_path},
      {"components", r.components},
      {"explained_variance", r.explained_variance},
      {"heldout_pose_vertex_error_mm", r.heldout_pose_vertex_error_mm},
      {"baseline_pose_vertex_error_mm", r.baseline_pose_vertex_error_mm},
      {"skinning_pose_vertex_error_mm",
       r.skinning_pose_vertex_error_mm < 0 ? json(nullptr) : json(r.skinning_pose_vertex_error_mm)},
      {"max_pose_vertex_error_mm", r.max_pose_vertex_error_mm},
      {"heldout_pose_errors", per_pose},
      {"heldout_shape_vertex_error_mm", r.heldout_shape_vertex_error_mm},
      {"shape_error_by_components", by_k},
      {"pose_meshes", {{"train", r.pose_meshes_train}, {"heldout", r.pose_meshes_heldout}}},
      {"shape_meshes", {{"train", r.shape_meshes_train}, {"heldout", r.shape_meshes_heldout}}},
      {"rotation_source", r.rotation_source},
      {"seconds", r.seconds},
      {"step_seconds", steps}};
}

absl::Status WriteJson(const std::string& path, const json& j) {
  std::ofstream f(path);
  f << j.dump(2) << "\n";
  if (!f) return absl::InternalError(path + ": cannot write");
  return absl::OkStatus();
}

// Loads or generates the database, learns, writes the model; the report as JSON.
absl::StatusOr<json> RunLearn(const DatabaseSource& source, const scape::LearnOptions& options,
                              const std::string& model_path) {
  const auto t0 = std::chrono::steady_clock::now();
  auto db = source.Load();
  if (!db.ok()) return db.status();
  const double load_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info("learn: database '{}' ready: {} vertices, {} pose and {} shape meshes ({:.1f} s)",
               db->name, db->template_mesh.NumVertices(),
               db->MeshesOf(scape::DatabaseSet::kPose).size(),
               db->MeshesOf(scape::DatabaseSet::kShape).size(), load_seconds);
  std::string last_step;
  int last_percent = -1;
  const bool tty = isatty(fileno(stderr));
  const auto progress = [&](const std::string& step, double f) {
    const int percent = static_cast<int>(100 * f);
    if (step == last_step && percent / 10 == last_percent / 10 && percent != 100) return;
    last_step = step;
    last_percent = percent;
    if (tty) {
      std::fprintf(stderr, "\r  %s: %3d%%%s", step.c_str(), percent, percent == 100 ? "\n" : "");
      std::fflush(stderr);
    } else if (percent == 100) {
      std::fprintf(stderr, "  %s: done\n", step.c_str());
    }
  };
  scape::LearnReport report;
  auto model = scape::LearnScapeModel(*db, options, &report, progress);
  if (!model.ok()) return model.status();
  model->metadata["date"] =
      absl::FormatTime("%Y-%m-%dT%H:%M:%SZ", absl::Now(), absl::UTCTimeZone());
  SCAPE_RETURN_IF_ERROR(scape::SaveModel(*model, model_path));
  json out = ReportJson(report, model_path);
  out["database"] = db->name;
  out["database_seconds"] = load_seconds;
  out["vertices"] = model->NumVertices();
  out["faces"] = model->NumFaces();
  return out;
}

// `scape bench eval`: observations rendered from a procedural-generator body (not from the model),
// then random hypotheses around the mean body evaluated on `threads` threads for `seconds` per
// configuration (full and low-detail mesh at full resolution, low detail at ½ and ¼).
absl::StatusOr<json> BenchEval(const std::string& model_path, int views, int width, int height,
                               int threads, int low_detail_faces, double seconds) {
  if (views < 1 || width < 16 || height < 16 || threads < 1 || !(seconds > 0))
    return absl::InvalidArgumentError(
        "bench eval: views, size, threads and seconds must be positive");
  SCAPE_ASSIGN_OR_RETURN(scape::ScapeModel loaded, scape::LoadModel(model_path));
  auto model = std::make_shared<const scape::ScapeModel>(std::move(loaded));
  const scape::CameraRig rig =
      scape::MakeRingRig(views, 3.0, 1.0, Eigen::Vector3d(0, 0, 0.9), width, height, 55.0);
  SCAPE_ASSIGN_OR_RETURN(std::shared_ptr<scape::SilhouetteRenderer> renderer,
                         scape::CpuRasterizer::Create());
  scape::HypothesisEvaluatorOptions eo;
  eo.low_detail_faces = low_detail_faces;
  SCAPE_ASSIGN_OR_RETURN(auto evaluator,
                         scape::HypothesisEvaluator::Create(model, rig, renderer, eo));

  // The observed person: a generated subject in a walking pose, rendered into the rig.
  scape::ProceduralBodyOptions po;
  SCAPE_ASSIGN_OR_RETURN(auto gen, scape::ProceduralBodyGenerator::Create(po));
  std::mt19937_64 rng(11);
  const scape::ProceduralSubject subject = gen.MakeSubject(gen.SampleFactors(rng));
  const scape::Vertices person = gen.Pose(subject, gen.SamplePose(43, rng));
  std::vector<cv::Mat> observed;
  SCAPE_RETURN_IF_ERROR(
      renderer->Render(person, gen.Template().template_mesh.faces, rig.cameras, &observed));
  SCAPE_RETURN_IF_ERROR(evaluator->SetObservations(observed));

  // Hypotheses: the mean body with pose, shape and position noise.
  constexpr int kHypotheses = 256;
  std::vector<scape::BodyParams> hyps(kHypotheses);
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
  for (const Config& c : configs) {
    const scape::EvaluationLevel level{c.level, std::string(c.mesh) == "low_detail"};
    for (int nthreads : {1, threads}) {
      std::vector<scape::EvaluationTiming> timing(nthreads);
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
      scape::EvaluationTiming sum;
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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"scape: learn SCAPE body models, synthesize bodies and captures, fit and evaluate"};
  app.require_subcommand(1);
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")
      ->capture_default_str();

  // tube-model
  auto* tube = app.add_subcommand("tube-model",
                                  "write a tube test model (a chain of parts on a closed tube)");
  scape::TubeModelOptions tube_opts;
  std::string tube_out;
  tube->add_option("--out", tube_out, "model file to write (.scape)")->required();
  tube->add_option("--rings", tube_opts.rings, "rings of vertices")->capture_default_str();
  tube->add_option("--segments", tube_opts.segments, "vertices per ring")->capture_default_str();
  tube->add_option("--parts", tube_opts.parts, "rigid parts along the chain")
      ->capture_default_str();
  tube->add_option("--betas", tube_opts.betas, "shape components")->capture_default_str();
  tube->add_option("--seed", tube_opts.seed, "random seed")->capture_default_str();

  // info
  auto* info = app.add_subcommand("info", "print a model's sizes, skeleton and metadata as JSON");
  std::string info_model;
  info->add_option("--model", info_model, "model file (.scape)")->required();

  // synthesize
  auto* synth =
      app.add_subcommand("synthesize", "synthesize one body from a model and print it as JSON");
  std::string synth_model, synth_out;
  std::vector<double> betas, body_pose, global_orient, transl;
  int random_pose_seed = -1;
  bool use_float = false;
  synth->add_option("--model", synth_model, "model file (.scape)")->required();
  synth->add_option("--out", synth_out, "mesh to write (.ply or .obj)");
  synth->add_option("--betas", betas, "shape coefficients, in standard deviations")->delimiter(',');
  synth->add_option("--body-pose", body_pose, "joint angles, radians, in the skeleton's DOF order")
      ->delimiter(',');
  synth->add_option("--global-orient", global_orient, "root rotation, axis-angle, radians")
      ->delimiter(',');
  synth->add_option("--transl", transl, "root translation, metres")->delimiter(',');
  synth->add_option("--random-pose", random_pose_seed,
                    "sample body_pose uniformly within the joint limits");
  synth->add_flag("--float", use_float, "synthesize in single precision");

  // database
  auto* database = app.add_subcommand("database", "write a generated body database to a folder");
  DatabaseSource db_source;
  std::string db_out;
  db_source.AddOptions(database);
  database->add_option("--out", db_out, "folder to write")->required();

  // learn
  auto* learn = app.add_subcommand("learn", "learn a SCAPE model from a body database");
  DatabaseSource learn_source;
  learn_source.AddOptions(learn);
  scape::LearnOptions learn_opts;
  std::string learn_out, learn_report;
  learn->add_option("--out", learn_out, "model file to write (.scape)")->required();
  learn->add_option("--report", learn_report, "JSON report to write (also printed)");
  learn
      ->add_option("--components", learn_opts.components,
                   "shape components (0: by explained variance)")
      ->capture_default_str();
  learn
      ->add_option("--explained-variance", learn_opts.explained_variance,
                   "variance the chosen components explain")
      ->capture_default_str();
  learn->add_option("--max-components", learn_opts.max_components, "most shape components")
      ->capture_default_str();
  learn
      ->add_option("--joints-per-face", learn_opts.joints_per_face,
                   "adjacent joints each triangle's pose deformation depends on")
      ->capture_default_str();
  learn
      ->add_option("--pose-smoothness", learn_opts.pose_smoothness,
                   "smoothness of Q between adjacent triangles of a part")
      ->capture_default_str();
  learn
      ->add_option("--shape-smoothness", learn_opts.shape_smoothness,
                   "smoothness of D between adjacent triangles")
      ->capture_default_str();
  learn->add_option("--pose-ridge", learn_opts.pose_ridge, "ridge weight of the pose regressors")
      ->capture_default_str();
  learn
      ->add_option("--holdout-every", learn_opts.holdout_every,
                   "hold out every N-th mesh of each set for evaluation (0: none)")
      ->capture_default_str();

  // bench
  auto* bench = app.add_subcommand("bench", "benchmarks that print figures and write JSON");
  bench->require_subcommand(1);
  auto* bench_learn = bench->add_subcommand(
      "learn", "learn from the procedural and MakeHuman databases; held-out errors and time");
  DatabaseSource bench_source;
  bench_source.makehuman = "../shared/makehuman";
  scape::LearnOptions bench_learn_opts;
  std::string bench_learn_dir = "out/bench";
  bench_learn->add_option("--makehuman-data", bench_source.makehuman, "MakeHuman data folder")
      ->capture_default_str();
  bench_learn
      ->add_option("--out-dir", bench_learn_dir, "folder for the models and bench_learn.json")
      ->capture_default_str();
  bench_learn->add_option("--seed", bench_source.seed, "database seed")->capture_default_str();

  auto* bench_eval = bench->add_subcommand(
      "eval", "hypotheses per second: synthesis + rendering of every view + Chamfer cost");
  std::string eval_model = "out/default.scape", eval_out = "out/bench/bench_eval.json";
  int eval_views = 4, eval_width = 320, eval_height = 240, eval_threads = 2, eval_faces = 4000;
  double eval_seconds = 3.0;
  bench_eval->add_option("--model", eval_model, "model file (.scape)")->capture_default_str();
  bench_eval->add_option("--views", eval_views, "cameras on a ring")->capture_default_str();
  bench_eval->add_option("--width", eval_width, "image width, pixels")->capture_default_str();
  bench_eval->add_option("--height", eval_height, "image height, pixels")->capture_default_str();
  bench_eval->add_option("--threads", eval_threads, "evaluating threads")->capture_default_str();
  bench_eval->add_option("--low-detail-faces", eval_faces, "faces of the low-detail mesh")
      ->capture_default_str();
  bench_eval->add_option("--seconds", eval_seconds, "time per configuration")
      ->capture_default_str();
  bench_eval->add_option("--out", eval_out, "JSON to write")->capture_default_str();

  // preview
  auto* preview = app.add_subcommand("preview", "paint flat-shaded views of meshes to a PNG");
  std::vector<std::string> preview_meshes;
  std::string preview_out, preview_parts;
  preview->add_option("--mesh", preview_meshes, "meshes (.ply, .obj), one row each")->required();
  preview->add_option("--parts", preview_parts, "model whose face parts colour the meshes");
  preview->add_option("--out", preview_out, "PNG to write")->required();

  const scape::tools::Command synth_command = scape::tools::AddSynthCommand(app);
  const scape::tools::Command fit_commands = scape::tools::AddFitCommands(app, *bench);

  CLI11_PARSE(app, argc, argv);
  spdlog::set_level(spdlog::level::from_str(log_level));

  if (*tube) {
    auto model = scape::MakeTubeModel(tube_opts);
    if (!model.ok()) return Fail(model.status());
    if (auto s = scape::SaveModel(*model, tube_out); !s.ok()) return Fail(s);
    std::cout << json{{"model", tube_out},
                      {"vertices", model->NumVertices()},
                      {"faces", model->NumFaces()},
                      {"parts", model->skeleton.NumJoints()},
                      {"betas", model->NumBetas()}}
                     .dump(2)
              << "\n";
    return 0;
  }

  if (synth_command.Chosen()) return synth_command.run();
  if (fit_commands.Chosen()) return fit_commands.run();

  if (*database) {
    auto db = db_source.Load();
    if (!db.ok()) return Fail(db.status());
    if (auto s = scape::WriteDatabase(db_out, *db); !s.ok()) return Fail(s);
    std::cout << json{{"database", db_out},
                      {"name", db->name},
                      {"vertices", db->template_mesh.NumVertices()},
                      {"faces", db->template_mesh.NumFaces()},
                      {"pose_meshes", db->MeshesOf(scape::DatabaseSet::kPose).size()},
                      {"shape_meshes", db->MeshesOf(scape::DatabaseSet::kShape).size()}}
                     .dump(2)
              << "\n";
    return 0;
  }

  if (*learn) {
    auto out = RunLearn(learn_source, learn_opts, learn_out);
    if (!out.ok()) return Fail(out.status());
    if (!learn_report.empty()) {
      if (auto st = WriteJson(learn_report, *out); !st.ok()) return Fail(st);
    }
    std::cout << out->dump(2) << "\n";
    return 0;
  }

  if (*bench_learn) {
    // Both database sources; MakeHuman only where its data folder exists.
    json results = json::array();
    std::error_code ec;
    std::filesystem::create_directories(bench_learn_dir, ec);
    for (const std::string& source : {std::string("procedural"), std::string("makehuman")}) {
      DatabaseSource src = bench_source;
      src.source = source;
      if (source == "makehuman" && !std::filesystem::exists(src.makehuman + "/3dobjs/base.obj")) {
        spdlog::warn("bench learn: no MakeHuman data at '{}': skipping that source", src.makehuman);
        continue;
      }
      auto out = RunLearn(src, bench_learn_opts, bench_learn_dir + "/" + source + ".scape");
      if (!out.ok()) return Fail(out.status());
      (*out)["source"] = source;
      results.push_back(*out);
      std::fprintf(
          stderr,
          "%-10s  pose %.2f mm (rigid %.2f, skinning %.2f)  shape %.2f mm at k=%d  %.1f s\n",
          source.c_str(), (*out)["heldout_pose_vertex_error_mm"].get<double>(),
          (*out)["baseline_pose_vertex_error_mm"].get<double>(),
          (*out)["skinning_pose_vertex_error_mm"].is_null()
              ? -1.0
              : (*out)["skinning_pose_vertex_error_mm"].get<double>(),
          (*out)["heldout_shape_vertex_error_mm"].get<double>(), (*out)["components"].get<int>(),
          (*out)["seconds"].get<double>());
      std::vector<std::pair<double, std::string>> worst;
      for (const json& e : (*out)["heldout_pose_errors"])
        worst.emplace_back(e["scape_mm"].get<double>(), e["pose"].get<std::string>());
      std::sort(worst.rbegin(), worst.rend());
      worst.resize(std::min<size_t>(worst.size(), 3));
      std::string line;
      for (const auto& [mm, pose] : worst) line += absl::StrFormat("  %s %.2f mm", pose, mm);
      std::fprintf(stderr, "%-10s  worst held-out poses:%s\n", "", line.c_str());
    }
    const json out = {{"benchmark", "learn"}, {"results", results}};
    if (auto st = WriteJson(bench_learn_dir + "/bench_learn.json", out); !st.ok()) return Fail(st);
    std::cout << out.dump(2) << "\n";
    return 0;
  }

  if (*bench_eval) {
    auto out = BenchEval(eval_model, eval_views, eval_width, eval_height, eval_threads, eval_faces,
                         eval_seconds);
    if (!out.ok()) return Fail(out.status());
    std::error_code ec;
    std::filesystem::create_directories(std::filesystem::path(eval_out).parent_path(), ec);
    if (auto st = WriteJson(eval_out, *out); !st.ok()) return Fail(st);
    std::cout << out->dump(2) << "\n";
    return 0;
  }

  if (*preview) {
    std::vector<scape::TriMesh> meshes;
    for (const std::string& p : preview_meshes) {
      auto m = scape::ReadMesh(p);
      if (!m.ok()) return Fail(m.status());
      meshes.push_back(std::move(*m));
    }
    std::vector<std::vector<int>> labels;
    if (!preview_parts.empty()) {
      auto model = scape::LoadModel(preview_parts);
      if (!model.ok()) return Fail(model.status());
      for (const auto& m : meshes) {
        if (m.NumFaces() != model->NumFaces())
          return Fail(
              absl::InvalidArgumentError("--parts: the model's face count differs from a mesh's"));
        labels.push_back(model->face_part);
      }
    }
    if (auto s = scape::WriteMeshPreview(preview_out, meshes, labels); !s.ok()) return Fail(s);
    std::cout << json{{"preview", preview_out}, {"meshes", meshes.size()}}.dump(2) << "\n";
    return 0;
  }

  if (*info) {
    auto model = scape::LoadModel(info_model);
    if (!model.ok()) return Fail(model.status());
    json joints = json::array();
    const scape::Skeleton& skel = model->skeleton;
    for (int i = 0; i < skel.NumJoints(); ++i) {
      const scape::Joint& j = skel.joint(i);
      // Each DOF as body_pose names it, with its axis in the body frame (the rest frame's column)
      // and its limits: what a body_pose written by hand has to follow.
      json dofs = json::array();
      for (size_t k = 0; k < j.dofs.size(); ++k) {
        const Eigen::Vector3d axis = j.frame.col(j.dofs[k].axis);
        dofs.push_back({{"name", skel.DofName(skel.DofOffset(i) + static_cast<int>(k))},
                        {"index", skel.DofOffset(i) + static_cast<int>(k)},
                        {"axis", {axis.x(), axis.y(), axis.z()}},
                        {"min_deg", j.dofs[k].min_angle * 180 / std::numbers::pi},
                        {"max_deg", j.dofs[k].max_angle * 180 / std::numbers::pi}});
      }
      joints.push_back(
          {{"name", j.name},
           {"parent", j.parent},
           {"rest_position", {j.rest_position.x(), j.rest_position.y(), j.rest_position.z()}},
           {"dofs", dofs}});
    }
    std::cout << json{{"vertices", model->NumVertices()},
                      {"faces", model->NumFaces()},
                      {"betas", model->NumBetas()},
                      {"shape_stddev", scape::JsonArray(model->shape_stddev)},
                      {"pose_dofs", model->skeleton.NumPoseDofs()},
                      {"units", model->units},
                      {"up", {model->up.x(), model->up.y(), model->up.z()}},
                      {"joints", joints},
                      {"metadata", model->metadata}}
                     .dump(2)
              << "\n";
    return 0;
  }

  if (*synth) {
    auto loaded = scape::LoadModel(synth_model);
    if (!loaded.ok()) return Fail(loaded.status());
    auto model = std::make_shared<const scape::ScapeModel>(std::move(*loaded));
    scape::SynthesizerOptions opts;
    if (use_float) opts.precision = scape::SynthesisPrecision::kFloat;
    const auto t0 = std::chrono::steady_clock::now();
    auto synthesizer = scape::Synthesizer::Create(model, opts);
    if (!synthesizer.ok()) return Fail(synthesizer.status());
    const auto t1 = std::chrono::steady_clock::now();

    scape::BodyParams params;
    params.body_pose = Eigen::VectorXd::Zero(model->skeleton.NumPoseDofs());
    if (random_pose_seed >= 0) {
      std::mt19937_64 rng(static_cast<uint64_t>(random_pose_seed));
      for (int j = 1; j < model->skeleton.NumJoints(); ++j) {
        const auto& jt = model->skeleton.joint(j);
        for (size_t d = 0; d < jt.dofs.size(); ++d) {
          params.body_pose[model->skeleton.DofOffset(j) + static_cast<int>(d)] =
              std::uniform_real_distribution<>(jt.dofs[d].min_angle, jt.dofs[d].max_angle)(rng);
        }
      }
    }
    if (!body_pose.empty())
      params.body_pose = Eigen::Map<Eigen::VectorXd>(body_pose.data(), body_pose.size());
    params.betas =
        Eigen::Map<Eigen::VectorXd>(betas.data(), static_cast<Eigen::Index>(betas.size()));
    if (!global_orient.empty() && global_orient.size() != 3) {
      return Fail(absl::InvalidArgumentError("--global-orient needs 3 values"));
    }
    if (!transl.empty() && transl.size() != 3)
      return Fail(absl::InvalidArgumentError("--transl needs 3 values"));
    if (!global_orient.empty()) params.global_orient = Eigen::Vector3d(global_orient.data());
    if (!transl.empty()) params.transl = Eigen::Vector3d(transl.data());

    scape::BodyMesh body;
    if (auto s = (*synthesizer)->Synthesize(params, &body); !s.ok()) return Fail(s);
    const auto t2 = std::chrono::steady_clock::now();
    if (!synth_out.empty()) {
      scape::TriMesh mesh{body.vertices, model->template_mesh.faces};
      if (auto s = scape::WriteMesh(synth_out, mesh); !s.ok()) return Fail(s);
    }
    const Eigen::Vector3d lo = body.vertices.colwise().minCoeff(),
                          hi = body.vertices.colwise().maxCoeff();
    std::vector<double> pose_out(params.body_pose.data(),
                                 params.body_pose.data() + params.body_pose.size());
    std::cout << json{{"vertices", body.vertices.rows()},
                      {"faces", model->NumFaces()},
                      {"body_pose", pose_out},
                      {"bbox_min", {lo.x(), lo.y(), lo.z()}},
                      {"bbox_max", {hi.x(), hi.y(), hi.z()}},
                      {"joints", JointsJson(model->skeleton, body.joints)},
                      {"factor_seconds", std::chrono::duration<double>(t1 - t0).count()},
                      {"synthesis_seconds", std::chrono::duration<double>(t2 - t1).count()},
                      {"mesh", synth_out}}
                     .dump(2)
              << "\n";
    return 0;
  }
  return 0;
}
