#pragma once

// Where `scape database`, `scape learn` and `scape bench learn` get a body database: a folder, the
// procedural generator or a MakeHuman data folder.

#include <cstdint>
#include <string>

#include <CLI/CLI.hpp>

#include "absl/status/statusor.h"
#include "core/databases/database.h"

namespace scape::tools {

struct DatabaseSource {
  std::string folder;                 // --database
  std::string source = "procedural";  // --source procedural | makehuman
  std::string makehuman;              // --makehuman-data
  int poses = 0;                      // 0: the generator's default
  int subjects = 0;                   // 0: the generator's default
  uint64_t seed = 1;

  // --database, --source, --makehuman-data, --poses, --subjects and --seed, bound to the fields.
  void AddOptions(CLI::App* app);
  // The folder's database, else the generated one; InvalidArgument naming the flag for a bad
  // source.
  absl::StatusOr<Database> Load() const;
};

}  // namespace scape::tools
