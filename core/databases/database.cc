#include "core/databases/database.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/geometry/mesh_io.h"
#include "core/util/file_io.h"
#include "core/util/json.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

constexpr char kManifest[] = "database.json";
constexpr char kTemplateFile[] = "template.ply";

const char* SetName(DatabaseSet set) { return set == DatabaseSet::kPose ? "pose" : "shape"; }

bool AllFinite(const Vertices& v) { return v.allFinite(); }

// Reads manifest fields with errors that name the field path.
class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  absl::Status Error(const std::string& field, const std::string& problem) const {
    return absl::InvalidArgumentError(absl::StrCat(file_, ": ", field, ": ", problem));
  }

  absl::StatusOr<const json*> Get(const json& obj, const std::string& path, const char* key,
                                  bool required) const {
    if (!obj.is_object()) return Error(path, "expected an object");
    auto it = obj.find(key);
    if (it == obj.end()) {
      if (required) return Error(Join(path, key), "missing");
      return nullptr;
    }
    return &*it;
  }

  absl::StatusOr<std::string> String(const json& obj, const std::string& path, const char* key,
                                     bool required, std::string fallback = "") const {
    SCAPE_ASSIGN_OR_RETURN(const json* v, Get(obj, path, key, required));
    if (v == nullptr) return fallback;
    if (!v->is_string()) return Error(Join(path, key), "expected a string");
    return v->get<std::string>();
  }

  absl::StatusOr<double> Number(const json& v, const std::string& field) const {
    if (!v.is_number()) return Error(field, "expected a number");
    const double x = v.get<double>();
    if (!std::isfinite(x)) return Error(field, "not finite");
    return x;
  }

  absl::StatusOr<int> Int(const json& v, const std::string& field) const {
    if (!v.is_number_integer()) return Error(field, "expected an integer");
    return v.get<int>();
  }

  // A numeric array, of `size` entries unless size < 0.
  absl::StatusOr<Eigen::VectorXd> Vector(const json& v, const std::string& field, int size) const {
    if (!v.is_array()) return Error(field, "expected an array of numbers");
    if (size >= 0 && static_cast<int>(v.size()) != size)
      return Error(field, absl::StrCat("expected ", size, " values, got ", v.size()));
    Eigen::VectorXd out(v.size());
    for (size_t i = 0; i < v.size(); ++i) {
      SCAPE_ASSIGN_OR_RETURN(out[i], Number(v[i], absl::StrCat(field, "[", i, "]")));
    }
    return out;
  }

  static std::string Join(const std::string& path, const std::string& key) {
    return path.empty() ? key : absl::StrCat(path, ".", key);
  }

 private:
  std::string file_;
};

absl::StatusOr<std::vector<Joint>> ReadJoints(const Reader& r, const json& arr,
                                              const std::string& field) {
  if (!arr.is_array() || arr.empty()) return r.Error(field, "expected a non-empty array of joints");
  std::vector<Joint> joints(arr.size());
  for (size_t j = 0; j < arr.size(); ++j) {
    const std::string path = absl::StrCat(field, "[", j, "]");
    const json& o = arr[j];
    Joint& joint = joints[j];
    SCAPE_ASSIGN_OR_RETURN(joint.name, r.String(o, path, "name", true));
    SCAPE_ASSIGN_OR_RETURN(const json* parent, r.Get(o, path, "parent", true));
    SCAPE_ASSIGN_OR_RETURN(joint.parent, r.Int(*parent, path + ".parent"));
    SCAPE_ASSIGN_OR_RETURN(const json* pos, r.Get(o, path, "position", true));
    SCAPE_ASSIGN_OR_RETURN(joint.rest_position, r.Vector(*pos, path + ".position", 3));
    SCAPE_ASSIGN_OR_RETURN(const json* frame, r.Get(o, path, "frame", false));
    if (frame != nullptr) {
      SCAPE_ASSIGN_OR_RETURN(Eigen::VectorXd f, r.Vector(*frame, path + ".frame", 9));
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) joint.frame(a, b) = f[3 * a + b];
    }
    SCAPE_ASSIGN_OR_RETURN(const json* dofs, r.Get(o, path, "dofs", false));
    if (dofs != nullptr) {
      if (!dofs->is_array()) return r.Error(path + ".dofs", "expected an array");
      for (size_t d = 0; d < dofs->size(); ++d) {
        const std::string dp = absl::StrCat(path, ".dofs[", d, "]");
        JointDof dof;
        SCAPE_ASSIGN_OR_RETURN(const json* axis, r.Get((*dofs)[d], dp, "axis", true));
        SCAPE_ASSIGN_OR_RETURN(dof.axis, r.Int(*axis, dp + ".axis"));
        SCAPE_ASSIGN_OR_RETURN(const json* lo, r.Get((*dofs)[d], dp, "min", true));
        SCAPE_ASSIGN_OR_RETURN(dof.min_angle, r.Number(*lo, dp + ".min"));
        SCAPE_ASSIGN_OR_RETURN(const json* hi, r.Get((*dofs)[d], dp, "max", true));
        SCAPE_ASSIGN_OR_RETURN(dof.max_angle, r.Number(*hi, dp + ".max"));
        joint.dofs.push_back(dof);
      }
    }
  }
  // Skeleton::Create names cycles, bad axes, limits and frames.
  auto skel = Skeleton::Create(joints);
  if (!skel.ok()) return r.Error(field, std::string(skel.status().message()));
  return joints;
}

absl::StatusOr<TriMesh> ReadMeshChecked(const fs::path& folder, const std::string& file) {
  const fs::path p = folder / file;
  if (!fs::exists(p)) return absl::NotFoundError(absl::StrCat(p.string(), ": no such mesh file"));
  return ReadMesh(p.string());
}

}  // namespace

std::vector<int> Database::MeshesOf(DatabaseSet set) const {
  std::vector<int> out;
  for (int i = 0; i < static_cast<int>(meshes.size()); ++i)
    if (meshes[i].set == set) out.push_back(i);
  return out;
}

absl::Status Database::Validate() const {
  const std::string db = absl::StrCat("database '", name, "'");
  const int nv = template_mesh.NumVertices(), nf = template_mesh.NumFaces();
  if (nv == 0 || nf == 0) return absl::InvalidArgumentError(db + ": template: empty mesh");
  if (!AllFinite(template_mesh.vertices))
    return absl::InvalidArgumentError(db + ": template: non-finite vertex");
  if (template_mesh.faces.minCoeff() < 0 || template_mesh.faces.maxCoeff() >= nv)
    return absl::InvalidArgumentError(db + ": template: face index out of range");
  auto skel = Skeleton::Create(joints);
  if (!skel.ok())
    return absl::InvalidArgumentError(absl::StrCat(db, ": joints: ", skel.status().message()));
  if (static_cast<int>(face_part.size()) != nf)
    return absl::InvalidArgumentError(
        absl::StrCat(db, ": face_parts: ", face_part.size(), " entries for ", nf, " faces"));
  for (int k = 0; k < nf; ++k)
    if (face_part[k] < 0 || face_part[k] >= static_cast<int>(joints.size()))
      return absl::InvalidArgumentError(
          absl::StrCat(db, ": face_parts[", k, "]: part ", face_part[k], " out of range"));
  if (skin_weights.size() > 0) {
    if (skin_weights.rows() != nv || skin_weights.cols() != static_cast<int>(joints.size()))
      return absl::InvalidArgumentError(absl::StrCat(db, ": skin_weights: ", skin_weights.rows(),
                                                     " by ", skin_weights.cols(), ", expected ", nv,
                                                     " by ", joints.size()));
    for (int v = 0; v < nv; ++v) {
      double sum = 0;
      for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(skin_weights, v); it;
           ++it) {
        if (!std::isfinite(it.value()) || it.value() < 0)
          return absl::InvalidArgumentError(
              absl::StrCat(db, ": skin_weights: vertex ", v, ": negative or non-finite weight"));
        sum += it.value();
      }
      if (std::abs(sum - 1.0) > 1e-6)
        return absl::InvalidArgumentError(
            absl::StrCat(db, ": skin_weights: vertex ", v, ": weights sum to ", sum, ", not 1"));
    }
  }
  if (meshes.empty()) return absl::InvalidArgumentError(db + ": no meshes");
  for (const DatabaseMesh& m : meshes) {
    const std::string where = absl::StrCat(db, ": mesh '", m.file, "'");
    if (m.file.empty()) return absl::InvalidArgumentError(db + ": a mesh has no file name");
    if (m.vertices.rows() != nv)
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": ", m.vertices.rows(), " vertices, the template has ", nv));
    if (!AllFinite(m.vertices)) return absl::InvalidArgumentError(where + ": non-finite vertex");
    if (m.subject.empty()) return absl::InvalidArgumentError(where + ": subject: empty");
    if (m.params && m.params->body_pose.size() != skel->NumPoseDofs())
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": body_pose: ", m.params->body_pose.size(),
                       " values, the skeleton has ", skel->NumPoseDofs()));
  }
  return absl::OkStatus();
}

absl::Status WriteDatabase(const std::string& folder, const Database& db) {
  SCAPE_RETURN_IF_ERROR(db.Validate());
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec)
    return absl::InternalError(absl::StrCat(folder, ": cannot create folder: ", ec.message()));
  const fs::path root(folder);
  SCAPE_RETURN_IF_ERROR(WritePly((root / kTemplateFile).string(), db.template_mesh));

  json tmpl;
  tmpl["mesh"] = kTemplateFile;
  tmpl["face_parts"] = db.face_part;
  json joints = json::array();
  for (const Joint& j : db.joints) {
    json o;
    o["name"] = j.name;
    o["parent"] = j.parent;
    o["position"] = {j.rest_position.x(), j.rest_position.y(), j.rest_position.z()};
    if (!j.frame.isIdentity(0)) {
      json f = json::array();
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) f.push_back(j.frame(a, b));
      o["frame"] = f;
    }
    json dofs = json::array();
    for (const JointDof& d : j.dofs)
      dofs.push_back({{"axis", d.axis}, {"min", d.min_angle}, {"max", d.max_angle}});
    o["dofs"] = dofs;
    joints.push_back(o);
  }
  tmpl["joints"] = joints;
  if (db.skin_weights.size() > 0) {
    json w = json::array();
    for (int v = 0; v < db.skin_weights.rows(); ++v) {
      json row = json::array();
      for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(db.skin_weights, v); it;
           ++it) {
        row.push_back(it.col());
        row.push_back(it.value());
      }
      w.push_back(row);
    }
    tmpl["skin_weights"] = w;
  }

  json meshes = json::array();
  TriMesh mesh;
  mesh.faces = db.template_mesh.faces;
  for (const DatabaseMesh& m : db.meshes) {
    const fs::path p = root / m.file;
    fs::create_directories(p.parent_path(), ec);
    mesh.vertices = m.vertices;
    SCAPE_RETURN_IF_ERROR(WriteMesh(p.string(), mesh));
    json o;
    o["file"] = m.file;
    o["subject"] = m.subject;
    o["pose"] = m.pose;
    o["set"] = SetName(m.set);
    if (m.params) {
      o["body_pose"] = JsonArray(m.params->body_pose);
      o["global_orient"] = JsonArray(m.params->global_orient);
      o["transl"] = JsonArray(m.params->transl);
      if (m.params->betas.size() > 0) o["betas"] = JsonArray(m.params->betas);
    }
    if (!m.measurements.empty()) o["measurements"] = m.measurements;
    meshes.push_back(o);
  }

  json manifest;
  manifest["format"] = "scape-database";
  manifest["format_version"] = 1;
  manifest["name"] = db.name;
  manifest["source"] = db.source;
  manifest["units"] = "m";
  manifest["up"] = {0, 0, 1};
  manifest["template"] = tmpl;
  manifest["meshes"] = meshes;
  std::ofstream out(root / kManifest);
  out << manifest.dump(1) << "\n";
  if (!out) return absl::InternalError(absl::StrCat((root / kManifest).string(), ": write failed"));
  return absl::OkStatus();
}

absl::StatusOr<Database> ReadDatabase(const std::string& folder) {
  const fs::path root(folder);
  const std::string file = (root / kManifest).string();
  SCAPE_ASSIGN_OR_RETURN(const std::string text, ReadFileBytes(file));
  json manifest;
  try {
    manifest = json::parse(text);
  } catch (const json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(file, ": not valid JSON: ", e.what()));
  }
  const Reader r(file);
  SCAPE_ASSIGN_OR_RETURN(std::string format, r.String(manifest, "", "format", true));
  if (format != "scape-database")
    return r.Error("format", absl::StrCat("expected \"scape-database\", got \"", format, "\""));
  SCAPE_ASSIGN_OR_RETURN(const json* version, r.Get(manifest, "", "format_version", true));
  SCAPE_ASSIGN_OR_RETURN(int v, r.Int(*version, "format_version"));
  if (v != 1)
    return r.Error("format_version", absl::StrCat("version ", v, " is not supported (1 is)"));
  Database db;
  SCAPE_ASSIGN_OR_RETURN(db.name, r.String(manifest, "", "name", false, root.filename().string()));
  SCAPE_ASSIGN_OR_RETURN(db.source, r.String(manifest, "", "source", false));
  SCAPE_ASSIGN_OR_RETURN(std::string units, r.String(manifest, "", "units", false, "m"));
  if (units != "m")
    return r.Error("units", absl::StrCat("\"", units, "\": only \"m\" is supported"));
  SCAPE_ASSIGN_OR_RETURN(const json* up, r.Get(manifest, "", "up", false));
  if (up != nullptr) {
    SCAPE_ASSIGN_OR_RETURN(Eigen::VectorXd u, r.Vector(*up, "up", 3));
    if ((u - Eigen::Vector3d::UnitZ()).norm() > 1e-9)
      return r.Error("up", "only +Z up ([0, 0, 1]) is supported; rotate the meshes");
  }

  SCAPE_ASSIGN_OR_RETURN(const json* tmpl, r.Get(manifest, "", "template", true));
  SCAPE_ASSIGN_OR_RETURN(std::string tmpl_file, r.String(*tmpl, "template", "mesh", true));
  SCAPE_ASSIGN_OR_RETURN(db.template_mesh, ReadMeshChecked(root, tmpl_file));
  const int nv = db.template_mesh.NumVertices(), nf = db.template_mesh.NumFaces();
  SCAPE_ASSIGN_OR_RETURN(const json* parts, r.Get(*tmpl, "template", "face_parts", true));
  if (!parts->is_array() || static_cast<int>(parts->size()) != nf)
    return r.Error("template.face_parts",
                   absl::StrCat("expected an array of ", nf, " part indices (one per face of ",
                                tmpl_file, ")"));
  db.face_part.resize(nf);
  for (int k = 0; k < nf; ++k) {
    SCAPE_ASSIGN_OR_RETURN(db.face_part[k],
                           r.Int((*parts)[k], absl::StrCat("template.face_parts[", k, "]")));
  }
  SCAPE_ASSIGN_OR_RETURN(const json* joints, r.Get(*tmpl, "template", "joints", true));
  SCAPE_ASSIGN_OR_RETURN(db.joints, ReadJoints(r, *joints, "template.joints"));
  const int nj = static_cast<int>(db.joints.size());
  SCAPE_ASSIGN_OR_RETURN(const json* weights, r.Get(*tmpl, "template", "skin_weights", false));
  if (weights != nullptr) {
    if (!weights->is_array() || static_cast<int>(weights->size()) != nv)
      return r.Error("template.skin_weights",
                     absl::StrCat("expected ", nv, " rows (one per vertex)"));
    std::vector<Eigen::Triplet<double>> trip;
    for (int i = 0; i < nv; ++i) {
      const json& row = (*weights)[i];
      const std::string field = absl::StrCat("template.skin_weights[", i, "]");
      if (!row.is_array() || row.size() % 2 != 0)
        return r.Error(field, "expected [joint, weight, joint, weight, ...]");
      for (size_t e = 0; e < row.size(); e += 2) {
        SCAPE_ASSIGN_OR_RETURN(int j, r.Int(row[e], field));
        if (j < 0 || j >= nj) return r.Error(field, absl::StrCat("joint ", j, " out of range"));
        SCAPE_ASSIGN_OR_RETURN(double w, r.Number(row[e + 1], field));
        trip.emplace_back(i, j, w);
      }
    }
    db.skin_weights.resize(nv, nj);
    db.skin_weights.setFromTriplets(trip.begin(), trip.end());
  }

  SCAPE_ASSIGN_OR_RETURN(const json* meshes, r.Get(manifest, "", "meshes", true));
  if (!meshes->is_array() || meshes->empty())
    return r.Error("meshes", "expected a non-empty array");
  const int ndofs = Skeleton::Create(db.joints)->NumPoseDofs();
  for (size_t i = 0; i < meshes->size(); ++i) {
    const json& o = (*meshes)[i];
    const std::string path = absl::StrCat("meshes[", i, "]");
    DatabaseMesh m;
    SCAPE_ASSIGN_OR_RETURN(m.file, r.String(o, path, "file", true));
    SCAPE_ASSIGN_OR_RETURN(m.subject, r.String(o, path, "subject", true));
    SCAPE_ASSIGN_OR_RETURN(m.pose, r.String(o, path, "pose", false, "rest"));
    SCAPE_ASSIGN_OR_RETURN(std::string set, r.String(o, path, "set", true));
    if (set == "pose") {
      m.set = DatabaseSet::kPose;
    } else if (set == "shape") {
      m.set = DatabaseSet::kShape;
    } else {
      return r.Error(path + ".set",
                     absl::StrCat("expected \"pose\" or \"shape\", got \"", set, "\""));
    }
    SCAPE_ASSIGN_OR_RETURN(const json* body_pose, r.Get(o, path, "body_pose", false));
    if (body_pose != nullptr) {
      BodyParams p;
      SCAPE_ASSIGN_OR_RETURN(p.body_pose, r.Vector(*body_pose, path + ".body_pose", ndofs));
      SCAPE_ASSIGN_OR_RETURN(const json* go, r.Get(o, path, "global_orient", false));
      if (go != nullptr) {
        SCAPE_ASSIGN_OR_RETURN(Eigen::VectorXd g, r.Vector(*go, path + ".global_orient", 3));
        p.global_orient = g;
      }
      SCAPE_ASSIGN_OR_RETURN(const json* tr, r.Get(o, path, "transl", false));
      if (tr != nullptr) {
        SCAPE_ASSIGN_OR_RETURN(Eigen::VectorXd t, r.Vector(*tr, path + ".transl", 3));
        p.transl = t;
      }
      SCAPE_ASSIGN_OR_RETURN(const json* betas, r.Get(o, path, "betas", false));
      if (betas != nullptr) {
        SCAPE_ASSIGN_OR_RETURN(p.betas, r.Vector(*betas, path + ".betas", -1));
      }
      m.params = p;
    }
    SCAPE_ASSIGN_OR_RETURN(const json* meas, r.Get(o, path, "measurements", false));
    if (meas != nullptr) {
      if (!meas->is_object()) return r.Error(path + ".measurements", "expected an object");
      for (auto it = meas->begin(); it != meas->end(); ++it) {
        SCAPE_ASSIGN_OR_RETURN(
            m.measurements[it.key()],
            r.Number(it.value(), absl::StrCat(path, ".measurements.", it.key())));
      }
    }
    SCAPE_ASSIGN_OR_RETURN(TriMesh mesh, ReadMeshChecked(root, m.file));
    if (mesh.NumVertices() != nv)
      return r.Error(path + ".file", absl::StrCat(m.file, " has ", mesh.NumVertices(),
                                                  " vertices, the template has ", nv));
    if (mesh.faces.rows() != nf || mesh.faces != db.template_mesh.faces)
      return r.Error(path + ".file",
                     absl::StrCat(m.file,
                                  ": triangles differ from the template's: the mesh is not "
                                  "in correspondence"));
    m.vertices = std::move(mesh.vertices);
    db.meshes.push_back(std::move(m));
  }
  SCAPE_RETURN_IF_ERROR(db.Validate());
  return db;
}

}  // namespace scape
