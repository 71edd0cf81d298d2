// `scape database --source procedural|makehuman [--makehuman-data DIR] --out DIR` (or --database
// DIR): writes a generated (or copied) body database to a folder and prints its sizes as JSON.
#include <iostream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "core/databases/database.h"
#include "tools/command.h"
#include "tools/database_source.h"

namespace scape::tools {
namespace {

using nlohmann::json;

struct DatabaseArgs {
  DatabaseSource source;
  std::string out;
};

int RunDatabase(const DatabaseArgs& a) {
  auto db = a.source.Load();
  if (!db.ok()) return Fail(db.status());
  if (auto s = WriteDatabase(a.out, *db); !s.ok()) return Fail(s);
  std::cout << json{{"database", a.out},
                    {"name", db->name},
                    {"vertices", db->template_mesh.NumVertices()},
                    {"faces", db->template_mesh.NumFaces()},
                    {"pose_meshes", db->MeshesOf(DatabaseSet::kPose).size()},
                    {"shape_meshes", db->MeshesOf(DatabaseSet::kShape).size()}}
                   .dump(2)
            << "\n";
  return 0;
}

}  // namespace

Command AddDatabaseCommand(CLI::App& app) {
  auto a = std::make_shared<DatabaseArgs>();
  CLI::App* database =
      app.add_subcommand("database", "write a generated body database to a folder");
  a->source.AddOptions(database);
  database->add_option("--out", a->out, "folder to write")->required();
  Command c;
  c.app = database;
  c.run = [a] { return RunDatabase(*a); };
  return c;
}

}  // namespace scape::tools
