#include "core/databases/database.h"

#include <filesystem>
#include <fstream>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/geometry/mesh_io.h"
#include "tests/testing/test_util.h"

namespace scape {
namespace {

using nlohmann::json;
using ::testing::HasSubstr;

// A small database: a cube template with two parts (bottom half, top half), three meshes.
Database TinyDatabase() {
  Database db;
  db.name = "tiny";
  db.source = "test";
  TriMesh& m = db.template_mesh;
  m.vertices.resize(8, 3);
  for (int i = 0; i < 8; ++i) m.vertices.row(i) << (i & 1), (i >> 1) & 1, (i >> 2) & 1;
  m.faces.resize(12, 3);
  m.faces << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4,
      6, 1, 3, 5, 3, 7, 5;
  db.face_part = {0, 0, 1, 1, 0, 1, 0, 1, 0, 1, 0, 1};
  db.joints = {Joint{"root", -1, {0.5, 0.5, 0}, Eigen::Matrix3d::Identity(), {}},
               Joint{"top",
                     0,
                     {0.5, 0.5, 0.5},
                     Eigen::Matrix3d::Identity(),
                     {JointDof{0, -1.0, 1.0}, JointDof{2, -0.5, 0.5}}}};
  std::vector<Eigen::Triplet<double>> w;
  for (int v = 0; v < 8; ++v) {
    w.emplace_back(v, 0, v < 4 ? 0.75 : 0.25);
    w.emplace_back(v, 1, v < 4 ? 0.25 : 0.75);
  }
  db.skin_weights.resize(8, 2);
  db.skin_weights.setFromTriplets(w.begin(), w.end());
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n;
  for (int i = 0; i < 3; ++i) {
    DatabaseMesh mesh;
    mesh.file = i < 2 ? "pose/p" + std::to_string(i) + ".ply" : "shape/s.obj";
    mesh.subject = i < 2 ? "a" : "b";
    mesh.pose = i < 2 ? "bend" + std::to_string(i) : "rest";
    mesh.set = i < 2 ? DatabaseSet::kPose : DatabaseSet::kShape;
    mesh.vertices = m.vertices;
    for (int v = 0; v < 8; ++v)
      for (int c = 0; c < 3; ++c) mesh.vertices(v, c) += 0.01 * n(rng);
    if (i == 0) {
      BodyParams p;
      p.body_pose = Eigen::Vector2d(0.3, -0.2);
      p.global_orient = Eigen::Vector3d(0.1, 0, 0);
      p.transl = Eigen::Vector3d(1, 2, 3);
      mesh.params = p;
    }
    if (i == 2) mesh.measurements = {{"height", 1.0}, {"mass", 70.5}};
    db.meshes.push_back(mesh);
  }
  return db;
}

json ReadJson(const std::string& path) {
  std::ifstream in(path);
  return json::parse(in);
}

void WriteJson(const std::string& path, const json& j) {
  std::ofstream out(path);
  out << j.dump(1);
}

TEST(Database, WriteReadRoundTripIsExact) {
  testing::TempDir dir;
  const Database db = TinyDatabase();
  ASSERT_TRUE(db.Validate().ok()) << db.Validate();
  const std::string folder = dir.File("db");
  ASSERT_TRUE(WriteDatabase(folder, db).ok());
  auto read = ReadDatabase(folder);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->name, "tiny");
  EXPECT_EQ(read->template_mesh.vertices, db.template_mesh.vertices);
  EXPECT_EQ(read->template_mesh.faces, db.template_mesh.faces);
  EXPECT_EQ(read->face_part, db.face_part);
  ASSERT_EQ(read->joints.size(), 2u);
  EXPECT_EQ(read->joints[1].name, "top");
  EXPECT_EQ(read->joints[1].dofs.size(), 2u);
  EXPECT_DOUBLE_EQ(read->joints[1].dofs[1].min_angle, -0.5);
  EXPECT_TRUE(read->skin_weights.isApprox(db.skin_weights));
  ASSERT_EQ(read->meshes.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(read->meshes[i].file, db.meshes[i].file);
    EXPECT_EQ(read->meshes[i].subject, db.meshes[i].subject);
    EXPECT_EQ(read->meshes[i].pose, db.meshes[i].pose);
    EXPECT_EQ(read->meshes[i].set, db.meshes[i].set);
    EXPECT_EQ(read->meshes[i].vertices, db.meshes[i].vertices) << i;  // binary PLY and 17-digit OBJ
  }
  ASSERT_TRUE(read->meshes[0].params.has_value());
  EXPECT_EQ(read->meshes[0].params->body_pose, db.meshes[0].params->body_pose);
  EXPECT_EQ(read->meshes[0].params->transl, db.meshes[0].params->transl);
  EXPECT_FALSE(read->meshes[1].params.has_value());
  EXPECT_DOUBLE_EQ(read->meshes[2].measurements.at("mass"), 70.5);
  EXPECT_EQ(read->MeshesOf(DatabaseSet::kPose), (std::vector<int>{0, 1}));
  EXPECT_EQ(read->MeshesOf(DatabaseSet::kShape), (std::vector<int>{2}));
}

// Each corruption of the manifest or the meshes gets an error naming the field or file.
struct Corruption {
  std::string name;
  std::function<void(const std::string& folder, json& manifest)> apply;
  std::string message;
};

class DatabaseCorruption : public ::testing::TestWithParam<Corruption> {};

TEST_P(DatabaseCorruption, IsRejectedWithItsOwnMessage) {
  testing::TempDir dir;
  const std::string folder = dir.File("db");
  ASSERT_TRUE(WriteDatabase(folder, TinyDatabase()).ok());
  const std::string manifest_path = folder + "/database.json";
  json manifest = ReadJson(manifest_path);
  GetParam().apply(folder, manifest);
  WriteJson(manifest_path, manifest);
  auto read = ReadDatabase(folder);
  ASSERT_FALSE(read.ok());
  EXPECT_THAT(std::string(read.status().message()), HasSubstr(GetParam().message));
}

INSTANTIATE_TEST_SUITE_P(
    All, DatabaseCorruption,
    ::testing::Values(
        Corruption{"format", [](auto&, json& m) { m["format"] = "other"; }, "format: expected"},
        Corruption{"version", [](auto&, json& m) { m["format_version"] = 7; }, "format_version"},
        Corruption{"units", [](auto&, json& m) { m["units"] = "mm"; }, "units"},
        Corruption{"up",
                   [](auto&, json& m) {
                     m["up"] = json::array({0, 1, 0});
                   },
                   "up: only +Z"},
        Corruption{"no_template", [](auto&, json& m) { m.erase("template"); }, "template: missing"},
        Corruption{"face_parts_length",
                   [](auto&, json& m) { m["template"]["face_parts"].erase(0); },
                   "template.face_parts: expected an array of 12"},
        Corruption{"face_part_range", [](auto&, json& m) { m["template"]["face_parts"][3] = 9; },
                   "face_parts[3]: part 9 out of range"},
        Corruption{"joint_cycle", [](auto&, json& m) { m["template"]["joints"][0]["parent"] = 1; },
                   "template.joints"},
        Corruption{"joint_position",
                   [](auto&, json& m) {
                     m["template"]["joints"][1]["position"] = json::array({1, 2});
                   },
                   "template.joints[1].position: expected 3 values"},
        Corruption{"dof_axis",
                   [](auto&, json& m) { m["template"]["joints"][1]["dofs"][0]["axis"] = "x"; },
                   "joints[1].dofs[0].axis: expected an integer"},
        Corruption{"weights_sum", [](auto&, json& m) { m["template"]["skin_weights"][2][1] = 0.5; },
                   "skin_weights: vertex 2: weights sum to"},
        Corruption{"weights_joint", [](auto&, json& m) { m["template"]["skin_weights"][2][0] = 5; },
                   "template.skin_weights[2]: joint 5 out of range"},
        Corruption{"set", [](auto&, json& m) { m["meshes"][1]["set"] = "poses"; },
                   "meshes[1].set: expected \"pose\" or \"shape\", got \"poses\""},
        Corruption{"subject", [](auto&, json& m) { m["meshes"][0].erase("subject"); },
                   "meshes[0].subject: missing"},
        Corruption{"body_pose",
                   [](auto&, json& m) {
                     m["meshes"][0]["body_pose"] = json::array({1, 2, 3});
                   },
                   "meshes[0].body_pose: expected 2 values"},
        Corruption{"not_finite",
                   [](auto&, json& m) {
                     m["meshes"][0]["transl"] = json::array({1, "nan", 3});
                   },
                   "meshes[0].transl[1]: expected a number"},
        Corruption{"missing_mesh",
                   [](auto&, json& m) { m["meshes"][2]["file"] = "shape/none.ply"; },
                   "shape/none.ply: no such mesh file"},
        Corruption{"vertex_count",
                   [](const std::string& folder, json&) {
                     TriMesh t;
                     t.vertices = Vertices::Zero(4, 3);
                     t.faces.resize(1, 3);
                     t.faces << 0, 1, 2;
                     ASSERT_TRUE(WritePly(folder + "/pose/p1.ply", t).ok());
                   },
                   "pose/p1.ply has 4 vertices, the template has 8"},
        Corruption{"not_in_correspondence",
                   [](const std::string& folder, json&) {
                     auto t = ReadPly(folder + "/pose/p0.ply");
                     ASSERT_TRUE(t.ok());
                     std::swap(t->faces(0, 1), t->faces(0, 2));
                     ASSERT_TRUE(WritePly(folder + "/pose/p0.ply", *t).ok());
                   },
                   "not in correspondence"},
        Corruption{"empty_meshes", [](auto&, json& m) { m["meshes"] = json::array(); },
                   "meshes: expected a non-empty array"}),
    [](const auto& info) { return info.param.name; });

TEST(Database, BadJsonAndMissingFolderAreReported) {
  testing::TempDir dir;
  auto missing = ReadDatabase(dir.File("nothing"));
  ASSERT_FALSE(missing.ok());
  EXPECT_THAT(std::string(missing.status().message()), HasSubstr("database.json"));
  std::filesystem::create_directories(dir.File("bad"));
  testing::WriteText(dir.File("bad/database.json"), "{\"format\": ");
  auto bad = ReadDatabase(dir.File("bad"));
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("not valid JSON"));
}

TEST(Database, ValidateNamesTheMeshAtFault) {
  Database db = TinyDatabase();
  db.meshes[1].vertices(3, 1) = std::nan("");
  EXPECT_THAT(std::string(db.Validate().message()),
              HasSubstr("mesh 'pose/p1.ply': non-finite vertex"));
  db = TinyDatabase();
  db.meshes[2].subject.clear();
  EXPECT_THAT(std::string(db.Validate().message()), HasSubstr("subject: empty"));
  db = TinyDatabase();
  db.meshes.clear();
  EXPECT_THAT(std::string(db.Validate().message()), HasSubstr("no meshes"));
}

}  // namespace
}  // namespace scape
