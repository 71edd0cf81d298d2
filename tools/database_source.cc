#include "tools/database_source.h"

#include "absl/strings/str_cat.h"
#include "core/databases/makehuman.h"
#include "core/databases/procedural_body.h"

namespace scape::tools {

void DatabaseSource::AddOptions(CLI::App* app) {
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

absl::StatusOr<Database> DatabaseSource::Load() const {
  if (!folder.empty()) return ReadDatabase(folder);
  if (source == "procedural") {
    ProceduralBodyOptions o;
    if (poses != 0) o.pose_count = poses;
    if (subjects > 0) o.shape_subjects = subjects;
    o.seed = seed;
    return MakeProceduralDatabase(o);
  }
  if (source == "makehuman") {
    if (makehuman.empty())
      return absl::InvalidArgumentError("--source makehuman needs --makehuman-data DIR");
    MakeHumanOptions o;
    o.data_dir = makehuman;
    if (poses != 0) o.pose_count = poses;
    if (subjects > 0) o.shape_subjects = subjects;
    o.seed = seed;
    return MakeMakeHumanDatabase(o);
  }
  return absl::InvalidArgumentError(
      absl::StrCat("--source: \"", source, "\" is not a generator (procedural or makehuman)"));
}

}  // namespace scape::tools
