#pragma once

// A `scape` subcommand defined in its own file: Add* functions register the subcommand and its
// options on the app and return what to run when it was chosen (after parsing).

#include <functional>

#include <CLI/CLI.hpp>

namespace scape::tools {

struct Command {
  CLI::App* app = nullptr;   // the subcommand, tested with `*command.app` after parsing
  std::function<int()> run;  // its exit code: 0 ok, 2 bad input, 1 other failure
  // Whether one of its subcommands was chosen, for Add* functions that register several (empty:
  // test `*app`).
  std::function<bool()> chosen;
  bool Chosen() const { return chosen ? chosen() : static_cast<bool>(*app); }
};

// `scape synth`: synthetic captures (tools/synth_command.cc).
Command AddSynthCommand(CLI::App& app);

// `scape fit`, `scape evaluate`, `scape capture import` and `scape bench fit`
// (tools/fit_command.cc).
Command AddFitCommands(CLI::App& app, CLI::App& bench);

}  // namespace scape::tools
