// `scape`: the offline tool. Its subcommands, one file each (tools/command.h):
//   scape tube-model --out M.scape        writes a tube test model (any mesh size)
//   scape info --model M.scape            prints the model's sizes, skeleton and metadata as JSON
//   scape synthesize --model M.scape ...  synthesizes one body, writes the mesh, prints JSON
//   scape database --source S --out DIR   writes a procedural or MakeHuman body database
//   scape learn --out M.scape ...         learns a SCAPE model from a database, writes a JSON
//   report scape bench learn | eval | fit        benchmarks that print figures and write JSON scape
//   preview --mesh F ... --out P.png  flat-shaded views of meshes, for looking at them scape synth
//   [overlay] ...             synthetic captures scape fit | evaluate | register       fits of a
//   capture folder, their accuracy, the floor scape capture import ...              a capture
//   folder from a calibration and masks
#include <string>
#include <vector>

#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include "tools/command.h"

namespace scape::tools {
namespace {

int Main(int argc, char** argv) {
  CLI::App app{"scape: learn SCAPE body models, synthesize bodies and captures, fit and evaluate"};
  app.require_subcommand(1);
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")
      ->capture_default_str();

  std::vector<Command> commands;
  commands.push_back(AddTubeModelCommand(app));
  commands.push_back(AddInfoCommand(app));
  commands.push_back(AddSynthesizeCommand(app));
  commands.push_back(AddDatabaseCommand(app));
  commands.push_back(AddLearnCommand(app));
  CLI::App* bench = app.add_subcommand("bench", "benchmarks that print figures and write JSON");
  bench->require_subcommand(1);
  commands.push_back(AddBenchLearnCommand(*bench));
  commands.push_back(AddBenchEvalCommand(*bench));
  commands.push_back(AddPreviewCommand(app));
  commands.push_back(AddSynthCommand(app));
  commands.push_back(AddFitCommand(app));
  commands.push_back(AddEvaluateCommand(app));
  commands.push_back(AddRegisterCommand(app));
  commands.push_back(AddCaptureImportCommand(app));
  commands.push_back(AddBenchFitCommand(*bench));
  commands.push_back(AddAnalyzeCommand(app));
  commands.push_back(AddBenchAnalyzeCommand(*bench));

  CLI11_PARSE(app, argc, argv);
  spdlog::set_level(spdlog::level::from_str(log_level));
  for (const Command& c : commands)
    if (c.Chosen()) return c.run();
  return 0;
}

}  // namespace
}  // namespace scape::tools

int main(int argc, char** argv) { return scape::tools::Main(argc, argv); }
