// `scape bench fit [--model M.scape|""] [--makehuman-model MH.scape|"" --makehuman-betas K
// --makehuman-data DIR] [--quick] [--modes ...] --out DIR`: the accuracy benchmark on held-out
// generator subjects (seed: scape-shape-and-pose-from-images §6): captures rendered with `scape
// synth`, a `registered` row per source (the floor), then the fits per condition, each row printed
// as it comes; writes DIR/bench_fit.json.
#include <algorithm>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/capture/capture.h"
#include "core/capture/fit_output.h"
#include "core/util/progress.h"
#include "core/util/status_macros.h"
#include "proto/model_io.h"
#include "tools/command.h"
#include "tools/fitting.h"

namespace scape::tools {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

struct BenchFitArgs {
  // The MakeHuman source runs when its model and data are there; `scape bench learn` writes the
  // model to <out-dir>/<source>.scape, out/bench/makehuman.scape by default.
  std::string model = "out/default.scape", makehuman_model = "out/bench/makehuman.scape",
              makehuman_data = "../shared/makehuman";
  // Shape coefficients searched with the MakeHuman model, whose shape space is richer than the
  // default model's; chosen by `scape register` on held-out MakeHuman meshes.
  int makehuman_betas = 12;
  std::string out = "out/bench/fit";
  int subjects = 2, frames = 4;
  std::string motion = "walk";
  uint64_t seed = 7;
  bool quick = false;  // fewer conditions (clean only)
  // The rows to run (registered, cold, track, cold_plain, cold_no_refine, track_no_jumps); empty:
  // all that the run has (registered only on clean silhouettes, the ablations not with --quick).
  std::vector<std::string> modes;
  SearchArgs search;
};

// Renders a held-out capture with `scape synth` itself (one code path for captures).
absl::Status SynthCapture(const std::string& cmdline) {
  CLI::App app;
  Command synth = AddSynthCommand(app);
  try {
    app.parse(cmdline, false);
  } catch (const CLI::ParseError& e) {
    return absl::InternalError(absl::StrCat("bench fit: synth arguments: ", e.what()));
  }
  if (synth.run() != 0) return absl::InternalError("bench fit: synth failed: " + cmdline);
  return absl::OkStatus();
}

absl::StatusOr<json> RunBenchFit(const BenchFitArgs& a) {
  const std::vector<std::string> known = {"registered", "cold",           "track",
                                          "cold_plain", "cold_no_refine", "track_no_jumps"};
  for (const std::string& m : a.modes)
    if (std::find(known.begin(), known.end(), m) == known.end())
      return absl::InvalidArgumentError(
          absl::StrCat("bench fit: --modes: '", m, "' is not one of ", absl::StrJoin(known, ", ")));
  const auto wanted = [&](const std::string& mode) {
    return a.modes.empty() || std::find(a.modes.begin(), a.modes.end(), mode) != a.modes.end();
  };
  struct Source {
    std::string name, model, generator;
    SearchArgs search;
  };
  std::vector<Source> sources;
  if (!a.model.empty()) sources.push_back({"default", a.model, "procedural", a.search});
  if (!a.makehuman_model.empty()) {
    if (fs::exists(a.makehuman_data) && fs::exists(a.makehuman_model)) {
      SearchArgs mh = a.search;
      mh.betas = a.makehuman_betas;
      sources.push_back({"makehuman", a.makehuman_model, "makehuman", mh});
    } else {
      spdlog::warn("bench fit: no MakeHuman model at '{}' or data at '{}': skipping it",
                   a.makehuman_model, a.makehuman_data);
    }
  }
  if (sources.empty())
    return absl::InvalidArgumentError(
        "bench fit: nothing to run: --model is \"\" and the MakeHuman source is skipped");
  json results = json::array();
  ProgressDisplay progress("bench fit", "", 0);
  const std::string noise = "--dilate 1 --jitter 1.5 --blobs 2 --holes 2";
  for (const Source& s : sources) {
    SCAPE_ASSIGN_OR_RETURN(ScapeModel m, LoadModel(s.model));
    auto model = std::make_shared<const ScapeModel>(std::move(m));
    for (const bool noisy : {false, true}) {
      if (noisy && a.quick) continue;
      struct Condition {
        std::string name;
        SearchArgs search;
      };
      std::vector<Condition> conditions;
      SearchArgs cold = s.search, track = s.search;
      cold.cold_every_frame = true;
      conditions.push_back({"cold", cold});
      conditions.push_back({"track", track});
      if (!noisy && !a.quick) {
        SearchArgs plain = cold, norefine = cold, nojumps = track;
        plain.plain = true;
        norefine.refine_sweeps = norefine.track_refine_sweeps = 0;
        norefine.outline_iterations = norefine.track_outline_iterations = 0;
        nojumps.no_jumps = true;
        conditions.push_back({"cold_plain", plain});
        conditions.push_back({"cold_no_refine", norefine});
        conditions.push_back({"track_no_jumps", nojumps});
      }
      std::erase_if(conditions, [&](const Condition& c) { return !wanted(c.name); });
      const bool floor = !noisy && wanted("registered");
      if (conditions.empty() && !floor) continue;
      const std::string dir =
          (fs::path(a.out) / absl::StrCat(s.name, noisy ? "_noisy" : "_clean")).string();
      std::string cmd = absl::StrCat("synth --generator ", s.generator, " --makehuman-data ",
                                     a.makehuman_data, " --subjects ", a.subjects, " --frames ",
                                     a.frames, " --motion ", a.motion, " --seed ", a.seed,
                                     " --ring 4 --width 320 --height 240 --overwrite --out ", dir);
      if (noisy) absl::StrAppend(&cmd, " ", noise);
      spdlog::info("bench fit: rendering {}", dir);
      progress.Begin(absl::StrCat("bench fit: rendering ", s.name), "", 0);
      SCAPE_RETURN_IF_ERROR(SynthCapture(cmd));
      SCAPE_ASSIGN_OR_RETURN(const Capture cap, ReadCapture(dir, true));
      // A row from a summary of `scape fit`'s kind, printed as it comes.
      auto add_row = [&](const std::string& mode, const json& summary) {
        json r = {{"model", s.name},
                  {"silhouettes", noisy ? "noisy" : "clean"},
                  {"mode", mode},
                  {"betas", s.search.betas},
                  {"frames", summary["frames"]}};
        for (const char* k : {"seconds_per_frame", "evaluations_per_frame", "tracked_frames",
                              "seconds_per_tracked_frame", "evaluations_per_tracked_frame",
                              "cold_frames", "seconds_per_cold_frame", "evaluations_per_cold_frame"})
          r[k] = summary[k];
        for (const auto& [k, v] : summary["accuracy"].items()) r[k] = v;
        std::cout << absl::StrFormat(
                         "%-9s %-6s %-15s MPJPE %6.1f mm  vertex %6.1f mm  height %6.1f mm  "
                         "precision %.3f  recall %.3f  %5.2f s/frame  %6.0f evaluations/frame\n",
                         s.name, noisy ? "noisy" : "clean", mode, r.value("mpjpe_mm", -1.0),
                         r.value("vertex_error_mm", -1.0), r.value("height_error_mm", -1.0),
                         r.value("precision", 0.0), r.value("recall", 0.0),
                         r["seconds_per_frame"].get<double>(),
                         r["evaluations_per_frame"].get<double>())
                  << absl::StrFormat("%-9s %-6s %-15s %.2f s per cold frame, %.2f s per tracked "
                                     "frame, %d flips\n",
                                     "", "", "", r["seconds_per_cold_frame"].get<double>(),
                                     r["seconds_per_tracked_frame"].get<double>(),
                                     r.value("flips", 0))
                  << (r["tracked_frames"].get<int>() > 0
                          ? absl::StrFormat("%-9s %-6s %-15s %d tracked frames: %.2f s and %.0f "
                                            "evaluations each\n",
                                            "", "", "", r["tracked_frames"].get<int>(),
                                            r["seconds_per_tracked_frame"].get<double>(),
                                            r["evaluations_per_tracked_frame"].get<double>())
                          : std::string())
                  << std::flush;
        results.push_back(r);
      };
      if (floor) {
        // The floor: the model registered in 3D to the truth meshes with the searched betas (its
        // evaluations are syntheses); the silhouettes score it as they score a fit.
        RegisterArgs ra;
        ra.betas = s.search.betas;
        ra.threads = s.search.threads;
        ra.cost_a = s.search.cost_a;
        ra.supersample = s.search.supersample;
        SCAPE_ASSIGN_OR_RETURN(
            const json reg,
            RegisterCapture(model, cap, ra, (fs::path(dir) / "registered").string()));
        add_row("registered", reg);
      }
      for (const Condition& c : conditions) {
        // Each subject is its own sequence: fit them separately.
        Fitted all;
        progress.Begin(
            absl::StrCat("bench fit: ", s.name, " ", noisy ? "noisy " : "clean ", c.name),
            "subjects", a.subjects);
        for (int subject = 0; subject < a.subjects; ++subject) {
          progress.Update(subject);
          Capture part = cap;
          part.frames.assign(cap.frames.begin() + subject * a.frames,
                             cap.frames.begin() + (subject + 1) * a.frames);
          const std::string out =
              (fs::path(dir) / "fits" / absl::StrCat(c.name, "_", subject)).string();
          SCAPE_ASSIGN_OR_RETURN(Fitted f, FitCapture(model, part, c.search, out, "ply", true));
          all.frames.insert(all.frames.end(), f.frames.begin(), f.frames.end());
          all.accuracy.insert(all.accuracy.end(), f.accuracy.begin(), f.accuracy.end());
        }
        add_row(c.name, FitSummaryJson(all.frames, all.accuracy));
      }
    }
  }
  if (results.empty())
    return absl::InvalidArgumentError(
        absl::StrCat("bench fit: --modes ", absl::StrJoin(a.modes, ","),
                     " selects no row of this run (the ablations are clean rows without --quick)"));
  json out = {{"benchmark", "fit"},
              {"views", 4},
              {"width", 320},
              {"height", 240},
              {"seed_paper",
               {{"precision", 0.8813},
                {"recall", 0.8509},
                {"height_error_mm", 5},
                {"evaluations_per_frame", 1500}}},
              {"results", results}};
  SCAPE_RETURN_IF_ERROR(WriteJsonFile((fs::path(a.out) / "bench_fit.json").string(), out));
  return out;
}

}  // namespace

Command AddBenchFitCommand(CLI::App& bench) {
  auto a = std::make_shared<BenchFitArgs>();
  CLI::App* bf = bench.add_subcommand(
      "fit",
      "accuracy of fitting held-out generator subjects: 4 views at 320x240, cold and tracking, "
      "clean and noisy (writes bench_fit.json)");
  bf->add_option("--model", a->model, "default model (\"\": none, only the MakeHuman source)")
      ->capture_default_str();
  bf->add_option("--makehuman-model", a->makehuman_model,
                 "a MakeHuman-learned model (skipped when absent; \"\": none)")
      ->capture_default_str();
  bf->add_option("--makehuman-betas", a->makehuman_betas, "shape coefficients searched with it")
      ->capture_default_str();
  bf->add_option("--makehuman-data", a->makehuman_data, "MakeHuman data folder")
      ->capture_default_str();
  bf->add_option("--subjects", a->subjects, "held-out subjects")->capture_default_str();
  bf->add_option("--frames", a->frames, "frames per subject")->capture_default_str();
  bf->add_option("--motion", a->motion, "held-out motion: walk or random")->capture_default_str();
  bf->add_option("--subject-seed", a->seed, "held-out subject and motion seed")
      ->capture_default_str();
  bf->add_option("--out", a->out, "output folder")->capture_default_str();
  bf->add_flag("--quick", a->quick, "clean silhouettes, cold and track only");
  bf->add_option("--modes", a->modes,
                 "only these rows, comma-separated: registered, cold, track, cold_plain, "
                 "cold_no_refine, track_no_jumps (the ablations are clean rows without --quick)")
      ->delimiter(',');
  a->search.Add(bf);
  Command c;
  c.app = bf;
  c.run = [a] {
    absl::StatusOr<json> out = RunBenchFit(*a);
    if (!out.ok()) return FailFitting(out.status());
    return 0;
  };
  return c;
}

}  // namespace scape::tools
