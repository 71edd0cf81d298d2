// `scape`: the offline tool. Its subcommands, one file each (tools/command.h):
//   scape tube-model --out M.scape          a tube test model (any mesh size)
//   scape info --model M.scape              the model's sizes, skeleton and metadata as JSON
//   scape synthesize --model M.scape ...    one body: the mesh, and JSON
//   scape database --source S --out DIR     a procedural or MakeHuman body database
//   scape learn --out M.scape ...           a SCAPE model learned from a database, a JSON report
//   scape bench learn | eval | fit | analyze  benchmarks that print figures and write JSON
//   scape preview --mesh F ... --out P.png  flat-shaded views of meshes, for looking at them
//   scape synth [overlay] ...               synthetic captures
//   scape fit | evaluate | register         fits of a capture folder, their accuracy, the floor
//   scape capture import ...                a capture folder from a calibration and masks
//   scape analyze --database DB --out DIR   posture-invariant shape analysis of a database
// Results go to stdout (JSON), the log to stderr; long work (fit, learn, bench) shows a progress
// line on stderr when it is a terminal (--no-progress: none).
#include <memory>
#include <string>
#include <vector>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include "core/util/progress.h"
#include "tools/command.h"

namespace scape::tools {
namespace {

int Main(int argc, char** argv) {
  // The log on stderr, so that stdout holds only the JSON a command prints; its lines go above
  // the progress line.
  spdlog::set_default_logger(std::make_shared<spdlog::logger>(
      "", ProgressAwareSink(std::make_shared<spdlog::sinks::stderr_color_sink_mt>())));
  CLI::App app{"scape: learn SCAPE body models, synthesize bodies and captures, fit and evaluate"};
  app.require_subcommand(1);
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")
      ->capture_default_str();
  bool no_progress = false;
  app.add_flag("--no-progress", no_progress, "no progress line on the terminal");

  std::vector<Command> commands;
  commands.push_back(AddTubeModelCommand(app));
  commands.push_back(AddInfoCommand(app));
  commands.push_back(AddSynthesizeCommand(app));
  commands.push_back(AddDatabaseCommand(app));
  commands.push_back(AddLearnCommand(app));
  commands.push_back(AddControlsCommand(app));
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
  commands.push_back(AddBenchRegisterCommand(*bench));

  CLI11_PARSE(app, argc, argv);
  spdlog::set_level(spdlog::level::from_str(log_level));
  EnableProgress(!no_progress);
  for (const Command& c : commands)
    if (c.Chosen()) return c.run();
  return 0;
}

}  // namespace
}  // namespace scape::tools

int main(int argc, char** argv) { return scape::tools::Main(argc, argv); }
