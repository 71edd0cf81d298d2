#include "tools/command.h"

namespace scape::tools {

Command AddSynthCommand(CLI::App& app) {
  Command c;
  c.app = app.add_subcommand("synth", "render synthetic silhouette captures (not yet available)");
  c.run = [] { return 1; };
  return c;
}

}  // namespace scape::tools
