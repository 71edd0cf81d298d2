// `scape database --source procedural|makehuman [--makehuman-data DIR] --out DIR` (or --database
// DIR): writes a generated (or copied) body database to a folder and prints its sizes as JSON.
// `scape database add --database DIR --mesh M.ply --subject S [--pose P] [--set shape|pose]`: adds
// a mesh in the database template's correspondence (e.g. `scape register scan`'s registered.ply),
// rigidly aligned onto the template unless --no-align, and rewrites the database.
#include <algorithm>
#include <iostream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "core/databases/database.h"
#include "core/geometry/mesh_io.h"
#include "core/geometry/mesh_ops.h"
#include "core/util/status_macros.h"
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

struct DatabaseAddArgs {
  std::string database, mesh, subject, pose = "rest", set = "shape";
  bool no_align = false;
};

absl::Status AddMesh(const DatabaseAddArgs& a) {
  SCAPE_ASSIGN_OR_RETURN(Database db, ReadDatabase(a.database));
  if (a.set != "shape" && a.set != "pose")
    return absl::InvalidArgumentError(absl::StrCat("--set '", a.set, "': expected shape or pose"));
  if (a.subject.empty()) return absl::InvalidArgumentError("--subject must not be empty");
  SCAPE_ASSIGN_OR_RETURN(const TriMesh mesh, ReadMesh(a.mesh));
  if (mesh.NumVertices() != db.template_mesh.NumVertices() ||
      mesh.NumFaces() != db.template_mesh.NumFaces() || mesh.faces != db.template_mesh.faces)
    return absl::InvalidArgumentError(
        absl::StrCat(a.mesh, ": ", mesh.NumVertices(), " vertices and ", mesh.NumFaces(),
                     " faces, not in the correspondence of ", a.database, "'s template (",
                     db.template_mesh.NumVertices(), " vertices, ", db.template_mesh.NumFaces(),
                     " faces); register it with that database's model first"));
  DatabaseMesh m;
  m.subject = a.subject;
  m.pose = a.pose;
  m.set = a.set == "shape" ? DatabaseSet::kShape : DatabaseSet::kPose;
  m.file =
      absl::StrCat(a.set, "/", absl::StrReplaceAll(a.subject + "_" + a.pose, {{"/", "_"}}), ".ply");
  for (const DatabaseMesh& other : db.meshes)
    if (other.file == m.file || (other.subject == m.subject && other.pose == m.pose))
      return absl::AlreadyExistsError(absl::StrCat(a.database, " already holds subject '",
                                                   m.subject, "' in pose '", m.pose, "' (",
                                                   other.file, ")"));
  m.vertices = a.no_align ? mesh.vertices : AlignedOnto(mesh.vertices, db.template_mesh.vertices);
  db.meshes.push_back(std::move(m));
  SCAPE_RETURN_IF_ERROR(db.Validate());
  SCAPE_RETURN_IF_ERROR(WriteDatabase(a.database, db));
  std::cout << json{{"database", a.database},
                    {"added", db.meshes.back().file},
                    {"pose_meshes", db.MeshesOf(DatabaseSet::kPose).size()},
                    {"shape_meshes", db.MeshesOf(DatabaseSet::kShape).size()}}
                   .dump(2)
            << "\n";
  return absl::OkStatus();
}

}  // namespace

Command AddDatabaseCommand(CLI::App& app) {
  auto a = std::make_shared<DatabaseArgs>();
  CLI::App* database =
      app.add_subcommand("database", "write a generated body database to a folder");
  a->source.AddOptions(database);
  database->add_option("--out", a->out, "folder to write (required)");
  auto add = std::make_shared<DatabaseAddArgs>();
  CLI::App* add_cmd = database->add_subcommand(
      "add", "add a mesh in the template's correspondence (e.g. a registered scan) to a database");
  add_cmd->add_option("--database", add->database, "database folder")->required();
  add_cmd->add_option("--mesh", add->mesh, "mesh (.ply or .obj) in the template's correspondence")
      ->required();
  add_cmd->add_option("--subject", add->subject, "subject identifier")->required();
  add_cmd->add_option("--pose", add->pose, "pose name")->capture_default_str();
  add_cmd->add_option("--set", add->set, "shape or pose")->capture_default_str();
  add_cmd->add_flag("--no-align", add->no_align, "keep the mesh where it is (no rigid alignment)");
  database->require_subcommand(0, 1);
  Command c;
  c.app = database;
  c.run = [a, add, add_cmd] {
    if (*add_cmd) {
      const absl::Status s = AddMesh(*add);
      return s.ok() ? 0
                    : Fail(s, {absl::StatusCode::kInvalidArgument, absl::StatusCode::kNotFound,
                               absl::StatusCode::kAlreadyExists});
    }
    if (a->out.empty())
      return Fail(
          absl::InvalidArgumentError("database: --out is required (or use `scape database add`)"));
    return RunDatabase(*a);
  };
  return c;
}

}  // namespace scape::tools
