// `scape bench learn [--makehuman-data DIR] [--out-dir DIR] [--seed S]`: learns a model from the
// procedural database and, where its data folder exists, from the MakeHuman one; prints the
// held-out errors (pose against the rigid-parts and skinning baselines, shape by components, the
// held-out coefficients' RMS) and times, writes <out-dir>/<source>.scape and
// <out-dir>/bench_learn.json (per source: `scape learn`'s report and
// heldout_shape_coefficient_rms5).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "core/learn/scape_learner.h"
#include "core/util/progress.h"
#include "tools/command.h"
#include "tools/database_source.h"
#include "tools/learning.h"

namespace scape::tools {
namespace {

using nlohmann::json;

struct BenchLearnArgs {
  DatabaseSource source;
  LearnOptions options;
  std::string out_dir = "out/bench";
};

// The root mean square of the held-out subjects' coefficient RMS over the first five components
// (fewer where fewer were learned) of a report's shape_error_by_components, in units of the
// components' stddevs (about 1 where the training subjects represent the population); null when
// there is none.
json CoefficientRms5(const json& by_components) {
  double sum_sq = 0;
  int n = 0;
  for (const json& k : by_components) {
    if (n == 5 || k["heldout_coefficient_rms"].is_null()) break;
    sum_sq += std::pow(k["heldout_coefficient_rms"].get<double>(), 2);
    ++n;
  }
  return n == 0 ? json(nullptr) : json(std::sqrt(sum_sq / n));
}

int RunBenchLearn(const BenchLearnArgs& a) {
  // Both database sources; MakeHuman only where its data folder exists.
  json results = json::array();
  std::error_code ec;
  std::filesystem::create_directories(a.out_dir, ec);
  ProgressDisplay progress("bench learn", "", 0);
  for (const std::string& source : {std::string("procedural"), std::string("makehuman")}) {
    progress.SetLabel("bench learn: " + source);
    DatabaseSource src = a.source;
    src.source = source;
    if (source == "makehuman" && !std::filesystem::exists(src.makehuman + "/3dobjs/base.obj")) {
      spdlog::warn("bench learn: no MakeHuman data at '{}': skipping that source", src.makehuman);
      continue;
    }
    auto out = RunLearn(src, a.options, a.out_dir + "/" + source + ".scape", /*control_samples=*/0);
    if (!out.ok()) return Fail(out.status());
    (*out)["source"] = source;
    (*out)["heldout_shape_coefficient_rms5"] = CoefficientRms5((*out)["shape_error_by_components"]);
    results.push_back(*out);
    std::fprintf(stderr,
                 "%-10s  pose %.2f mm (rigid %.2f, skinning %.2f)  shape %.2f mm at k=%d  %.1f s\n",
                 source.c_str(), (*out)["heldout_pose_vertex_error_mm"].get<double>(),
                 (*out)["baseline_pose_vertex_error_mm"].get<double>(),
                 (*out)["skinning_pose_vertex_error_mm"].is_null()
                     ? -1.0
                     : (*out)["skinning_pose_vertex_error_mm"].get<double>(),
                 (*out)["heldout_shape_vertex_error_mm"].get<double>(),
                 (*out)["components"].get<int>(), (*out)["seconds"].get<double>());
    std::vector<std::pair<double, std::string>> worst;
    for (const json& e : (*out)["heldout_pose_errors"])
      worst.emplace_back(e["scape_mm"].get<double>(), e["pose"].get<std::string>());
    std::sort(worst.rbegin(), worst.rend());
    worst.resize(std::min<size_t>(worst.size(), 3));
    std::string line;
    for (const auto& [mm, pose] : worst) line += absl::StrFormat("  %s %.2f mm", pose, mm);
    std::fprintf(stderr, "%-10s  worst held-out poses:%s\n", "", line.c_str());
    std::string by_k;
    int shown = 0;
    for (const json& k : (*out)["shape_error_by_components"]) {
      if (shown == 12) break;
      by_k += absl::StrFormat(" %.2f", k["vertex_error_mm"].get<double>());
      ++shown;
    }
    const json& rms5 = (*out)["heldout_shape_coefficient_rms5"];
    std::fprintf(stderr,
                 "%-10s  shape mm by components 1..%d:%s  held-out coefficient rms (k <= 5) %.2f\n",
                 "", shown, by_k.c_str(), rms5.is_null() ? -1.0 : rms5.get<double>());
  }
  const json out = {{"benchmark", "learn"}, {"results", results}};
  if (auto st = WriteJsonFile(a.out_dir + "/bench_learn.json", out); !st.ok()) return Fail(st);
  std::cout << out.dump(2) << "\n";
  return 0;
}

}  // namespace

Command AddBenchLearnCommand(CLI::App& bench) {
  auto a = std::make_shared<BenchLearnArgs>();
  a->source.makehuman = "../shared/makehuman";
  CLI::App* learn = bench.add_subcommand(
      "learn", "learn from the procedural and MakeHuman databases; held-out errors and time");
  learn->add_option("--makehuman-data", a->source.makehuman, "MakeHuman data folder")
      ->capture_default_str();
  learn->add_option("--out-dir", a->out_dir, "folder for the models and bench_learn.json")
      ->capture_default_str();
  learn->add_option("--seed", a->source.seed, "database seed")->capture_default_str();
  Command c;
  c.app = learn;
  c.run = [a] { return RunBenchLearn(*a); };
  return c;
}

}  // namespace scape::tools
