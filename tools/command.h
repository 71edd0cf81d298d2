#pragma once

// A `scape` subcommand defined in its own file: Add* functions register the subcommand and its
// options on the app and return what to run when it was chosen (after parsing). tools/scape_main.cc
// registers them in the order `scape --help` lists them.

#include <functional>
#include <initializer_list>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "absl/status/status.h"

namespace scape::tools {

struct Command {
  CLI::App* app = nullptr;   // the subcommand, tested with `*command.app` after parsing
  std::function<int()> run;  // its exit code: 0 ok, 2 bad input, 1 other failure
  // Whether one of its subcommands was chosen, for Add* functions that register several (empty:
  // test `*app`).
  std::function<bool()> chosen;
  bool Chosen() const { return chosen ? chosen() : static_cast<bool>(*app); }
};

// Prints "scape: error: <message>" to stderr and returns the exit code: 2 (bad input) when the
// status's code is one of `bad_input`, else 1.
int Fail(const absl::Status& status,
         std::initializer_list<absl::StatusCode> bad_input = {absl::StatusCode::kInvalidArgument});

// Writes `j` to `path` as JSON indented by 2 with a final newline; Internal naming the file when
// it cannot.
absl::Status WriteJsonFile(const std::string& path, const nlohmann::json& j);

// `scape analyze` (tools/analyze_command.cc).
Command AddAnalyzeCommand(CLI::App& app);
// `scape tube-model` (tools/tube_model_command.cc).
Command AddTubeModelCommand(CLI::App& app);
// `scape info` (tools/info_command.cc).
Command AddInfoCommand(CLI::App& app);
// `scape synthesize` (tools/synthesize_command.cc).
Command AddSynthesizeCommand(CLI::App& app);
// `scape database` (tools/database_command.cc).
Command AddDatabaseCommand(CLI::App& app);
// `scape learn` (tools/learn_command.cc).
Command AddLearnCommand(CLI::App& app);
// `scape controls` (tools/learn_command.cc).
Command AddControlsCommand(CLI::App& app);
// `scape bench learn` on the `bench` subcommand (tools/bench_learn_command.cc).
Command AddBenchLearnCommand(CLI::App& bench);
// `scape bench eval` on the `bench` subcommand (tools/bench_eval_command.cc).
Command AddBenchEvalCommand(CLI::App& bench);
// `scape preview` (tools/preview_command.cc).
Command AddPreviewCommand(CLI::App& app);
// `scape synth` and `scape synth overlay` (tools/synth_command.cc).
Command AddSynthCommand(CLI::App& app);
// `scape fit` (tools/fit_command.cc).
Command AddFitCommand(CLI::App& app);
// `scape evaluate` (tools/evaluate_command.cc).
Command AddEvaluateCommand(CLI::App& app);
// `scape register` (tools/register_command.cc).
Command AddRegisterCommand(CLI::App& app);
// `scape capture` and `scape capture import` (tools/capture_import_command.cc).
Command AddCaptureImportCommand(CLI::App& app);
// `scape bench fit` on the `bench` subcommand (tools/bench_fit_command.cc).
Command AddBenchFitCommand(CLI::App& bench);
// `scape bench analyze` on the `bench` subcommand (tools/bench_analyze_command.cc).
Command AddBenchAnalyzeCommand(CLI::App& bench);
// `scape bench register` on the `bench` subcommand (tools/bench_register_command.cc).
Command AddBenchRegisterCommand(CLI::App& bench);

}  // namespace scape::tools
