// `scape analyze --database DB --out DIR`: posture-invariant shape analysis of a body database
// (seed: posture-invariant-shape-analysis §3.2–§4.3). What it writes to DIR:
// tools/analysis_report.h.

#include <iostream>
#include <memory>
#include <string>

#include "core/databases/database.h"
#include "tools/analysis_report.h"
#include "tools/command.h"

namespace scape::tools {
namespace {

using nlohmann::json;

struct AnalyzeArgs {
  std::string database;
  std::string out;
  AnalysisOptions options;
};

int RunAnalyze(const AnalyzeArgs& a) {
  auto db = ReadDatabase(a.database);
  if (!db.ok()) return Fail(db.status());
  auto analysis = AnalyzeDatabase(*db, a.database, a.options, a.out);
  if (!analysis.ok()) return Fail(analysis.status());
  const json& r = analysis->report;
  std::cout << json{{"meshes", r["meshes"]},
                    {"out", a.out},
                    {"components_95",
                     {{"posture_invariant", r["posture_invariant"]["components_95"]},
                      {"standard", r["standard"]["components_95"]}}},
                    {"posture_spread_ratio", r["posture_spread_ratio"]}}
                   .dump(2)
            << "\n";
  return 0;
}

}  // namespace

Command AddAnalyzeCommand(CLI::App& app) {
  auto a = std::make_shared<AnalyzeArgs>();
  CLI::App* cmd = app.add_subcommand(
      "analyze",
      "posture-invariant shape analysis of a body database: both shape spaces, their compactness, "
      "generalization and specificity (analysis.json, curves and component previews as PNG)");
  cmd->add_option("--database", a->database, "database folder (database.json)")->required();
  cmd->add_option("--out", a->out, "output folder")->required();
  cmd->add_option("--components", a->options.components, "components k = 1 … K measured, >= 1")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--specificity-samples", a->options.specificity_samples,
                  "random shapes per k for the specificity, >= 1")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--scale-sources", a->options.scale_sources,
                  "fast-marching sources of each mesh's mean geodesic distance, >= 1")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--preview-components", a->options.preview_components,
                  "components drawn at ±3 standard deviations, >= 0")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--seed", a->options.seed, "random seed (geodesic sources, specificity samples)")
      ->capture_default_str();
  Command c;
  c.app = cmd;
  c.run = [a] { return RunAnalyze(*a); };
  return c;
}

}  // namespace scape::tools
