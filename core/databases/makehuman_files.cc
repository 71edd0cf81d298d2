#include "core/databases/makehuman_files.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <utility>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/geometry/mesh_io.h"
#include "core/util/file_io.h"
#include "core/util/status_macros.h"

namespace scape::makehuman_internal {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

absl::StatusOr<json> ReadJson(const std::string& path) {
  SCAPE_ASSIGN_OR_RETURN(std::string text, ReadFileBytes(path));
  try {
    return json::parse(text);
  } catch (const json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": invalid JSON: ", e.what()));
  }
}

const char* SkipBlanks(const char* p, const char* end) {
  while (p < end && (*p == ' ' || *p == '\t' || *p == '\r')) ++p;
  return p;
}

}  // namespace

Eigen::Matrix3d BodyFromMakeHuman() {
  Eigen::Matrix3d a;
  a << -1, 0, 0, 0, 0, 1, 0, 1, 0;
  return a;
}

absl::StatusOr<Target> ReadTarget(const std::string& path, int num_vertices) {
  SCAPE_ASSIGN_OR_RETURN(const std::string text, ReadFileBytes(path));
  Target t;
  const char* p = text.data();
  const char* const end = p + text.size();
  for (int line = 1; p < end; ++line) {
    const char* eol = static_cast<const char*>(std::memchr(p, '\n', end - p));
    if (eol == nullptr) eol = end;
    p = SkipBlanks(p, eol);
    if (p == eol || *p == '#') {
      p = eol + 1;
      continue;
    }
    int index = 0;
    auto r = std::from_chars(p, eol, index);
    if (r.ec != std::errc() || index < 0 || index >= num_vertices) {
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": line ", line, ": expected a vertex index in [0, ", num_vertices, ")"));
    }
    p = r.ptr;
    float d[3];
    for (int k = 0; k < 3; ++k) {
      p = SkipBlanks(p, eol);
      r = std::from_chars(p, eol, d[k]);
      if (r.ec != std::errc() || !std::isfinite(d[k])) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": line ", line, ": expected 3 finite offsets after the index"));
      }
      p = r.ptr;
    }
    if (SkipBlanks(p, eol) != eol) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": line ", line, ": unexpected text after the offsets"));
    }
    t.index.push_back(index);
    t.delta.insert(t.delta.end(), d, d + 3);
    p = eol + 1;
  }
  return t;
}

absl::StatusOr<BaseMesh> ReadBaseMesh(const std::string& path) {
  SCAPE_ASSIGN_OR_RETURN(ObjMesh obj, ReadObj(path));
  BaseMesh base;
  const auto group = std::find(obj.group_names.begin(), obj.group_names.end(), "body");
  if (group == obj.group_names.end()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": no group 'body'"));
  }
  const int body_group = static_cast<int>(group - obj.group_names.begin());
  std::vector<int> rows;
  int max_index = -1;
  for (int f = 0; f < obj.mesh.NumFaces(); ++f) {
    if (obj.face_group[f] != body_group) continue;
    rows.push_back(f);
    max_index = std::max(max_index, obj.mesh.faces.row(f).maxCoeff());
  }
  if (rows.empty())
    return absl::InvalidArgumentError(absl::StrCat(path, ": group 'body' is empty"));
  base.num_body = max_index + 1;
  base.faces.resize(static_cast<int>(rows.size()), 3);
  std::vector<char> used(base.num_body, 0);
  for (size_t i = 0; i < rows.size(); ++i) {
    base.faces.row(static_cast<int>(i)) = obj.mesh.faces.row(rows[i]);
    for (int c = 0; c < 3; ++c) used[obj.mesh.faces(rows[i], c)] = 1;
  }
  for (int v = 0; v < base.num_body; ++v) {
    if (!used[v]) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": vertex ", v, " is not used by group 'body' although vertex ",
                       max_index, " is (the body must be the first vertices)"));
    }
  }
  base.vertices = std::move(obj.mesh.vertices);
  return base;
}

absl::StatusOr<SkeletonFile> ReadSkeletonFile(const std::string& path, int num_vertices) {
  SCAPE_ASSIGN_OR_RETURN(const json doc, ReadJson(path));
  if (!doc.is_object() || !doc.contains("bones") || !doc["bones"].is_object() ||
      !doc.contains("joints") || !doc["joints"].is_object()) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": expected objects 'bones' and 'joints'"));
  }
  SkeletonFile file;
  std::map<std::string, int> joint_index;
  const int nv = num_vertices;
  for (const auto& [name, ids] : doc["joints"].items()) {
    if (!ids.is_array() || ids.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": joints.", name, ": expected a non-empty array of vertex indices"));
    }
    std::vector<int> group;
    for (const json& id : ids) {
      if (!id.is_number_integer() || id.get<int64_t>() < 0 || id.get<int64_t>() >= nv) {
        return absl::InvalidArgumentError(absl::StrCat(path, ": joints.", name, ": ", id.dump(),
                                                       " is not a vertex index in [0, ", nv, ")"));
      }
      group.push_back(id.get<int>());
    }
    joint_index[name] = static_cast<int>(file.joint_vertices.size());
    file.joint_vertices.push_back(std::move(group));
  }
  // Bones as listed, then reordered parents first.
  struct RawBone {
    std::string name, parent;
    int head = -1;
  };
  std::vector<RawBone> raw;
  std::map<std::string, int> raw_index;
  for (const auto& [name, bone] : doc["bones"].items()) {
    const std::string where = absl::StrCat(path, ": bones.", name);
    if (!bone.is_object() || !bone.contains("head") || !bone["head"].is_string()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ".head: expected a joint name"));
    }
    RawBone r;
    r.name = name;
    const std::string head = bone["head"].get<std::string>();
    const auto it = joint_index.find(head);
    if (it == joint_index.end()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ".head: unknown joint '", head, "'"));
    }
    r.head = it->second;
    if (bone.contains("parent") && !bone["parent"].is_null()) {
      if (!bone["parent"].is_string()) {
        return absl::InvalidArgumentError(absl::StrCat(where, ".parent: expected a bone name"));
      }
      r.parent = bone["parent"].get<std::string>();
    }
    raw_index[name] = static_cast<int>(raw.size());
    raw.push_back(std::move(r));
  }
  std::vector<std::vector<int>> children(raw.size());
  int root = -1;
  for (size_t i = 0; i < raw.size(); ++i) {
    if (raw[i].parent.empty()) {
      if (root >= 0) {
        return absl::InvalidArgumentError(absl::StrCat(path, ": bones '", raw[root].name, "' and '",
                                                       raw[i].name, "' both have no parent"));
      }
      root = static_cast<int>(i);
      continue;
    }
    const auto it = raw_index.find(raw[i].parent);
    if (it == raw_index.end()) {
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": bones.", raw[i].name, ".parent: unknown bone '", raw[i].parent, "'"));
    }
    children[it->second].push_back(static_cast<int>(i));
  }
  if (root < 0) return absl::InvalidArgumentError(absl::StrCat(path, ": no root bone"));
  std::vector<int> order = {root};
  for (size_t k = 0; k < order.size(); ++k) {
    for (int c : children[order[k]]) order.push_back(c);
  }
  if (order.size() != raw.size()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": the bones' parents form a cycle"));
  }
  for (int i : order) {
    file.bone_index[raw[i].name] = static_cast<int>(file.bone_names.size());
    file.bone_names.push_back(raw[i].name);
    file.bone_head.push_back(raw[i].head);
    file.bone_parent.push_back(raw[i].parent.empty() ? -1 : file.bone_index.at(raw[i].parent));
  }
  return file;
}

absl::StatusOr<SkinWeights> ReadSkinWeights(const std::string& path,
                                            const std::map<std::string, int>& bone_index,
                                            int num_body, int num_vertices) {
  SCAPE_ASSIGN_OR_RETURN(const json doc, ReadJson(path));
  if (!doc.is_object() || !doc.contains("weights") || !doc["weights"].is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": expected an object 'weights'"));
  }
  const int nv = num_body;
  const int total = num_vertices;
  std::vector<std::vector<std::pair<int, double>>> per_vertex(nv);
  for (const auto& [name, list] : doc["weights"].items()) {
    const auto it = bone_index.find(name);
    if (it == bone_index.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": weights.", name, ": not a bone of the skeleton"));
    }
    if (!list.is_array()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": weights.", name, ": expected [[vertex, weight], ...]"));
    }
    for (const json& entry : list) {
      if (!entry.is_array() || entry.size() != 2 || !entry[0].is_number_integer() ||
          !entry[1].is_number()) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": weights.", name, ": bad entry ", entry.dump()));
      }
      const int64_t v = entry[0].get<int64_t>();
      const double w = entry[1].get<double>();
      if (v < 0 || v >= total || !std::isfinite(w) || w < 0) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": weights.", name, ": entry ", entry.dump(), " out of range"));
      }
      if (v < nv && w > 0) per_vertex[v].push_back({it->second, w});
    }
  }
  SkinWeights sw;
  sw.offset.assign(1, 0);
  for (int v = 0; v < nv; ++v) {
    double sum = 0;
    for (const auto& [b, w] : per_vertex[v]) sum += w;
    if (sum <= 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": body vertex ", v, " has no skin weight"));
    }
    std::sort(per_vertex[v].begin(), per_vertex[v].end());
    for (const auto& [b, w] : per_vertex[v]) {
      sw.bone.push_back(b);
      sw.weight.push_back(w / sum);
    }
    sw.offset.push_back(static_cast<int>(sw.bone.size()));
  }
  return sw;
}

absl::StatusOr<Modifiers> ReadModifiers(const std::string& data_dir) {
  struct File {
    const char* name;
    bool required;
  };
  const File files[] = {{"modeling_modifiers.json", true},
                        {"measurement_modifiers.json", true},
                        {"bodyshapes_modifiers.json", false}};
  Modifiers modifiers;
  std::error_code ec;
  for (const File& f : files) {
    const std::string path = absl::StrCat(data_dir, "/modifiers/", f.name);
    if (!f.required && !fs::exists(path, ec)) continue;
    SCAPE_ASSIGN_OR_RETURN(const json doc, ReadJson(path));
    if (!doc.is_array())
      return absl::InvalidArgumentError(absl::StrCat(path, ": expected an array"));
    for (size_t g = 0; g < doc.size(); ++g) {
      const json& group = doc[g];
      const std::string where = absl::StrCat(path, ": [", g, "]");
      if (!group.is_object() || !group.contains("group") || !group["group"].is_string() ||
          !group.contains("modifiers") || !group["modifiers"].is_array()) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, ": expected {\"group\": name, \"modifiers\": [...]}"));
      }
      const std::string group_name = group["group"].get<std::string>();
      for (const json& m : group["modifiers"]) {
        if (!m.is_object() || !m.contains("target")) continue;  // macro modifiers are built in
        if (!m["target"].is_string()) {
          return absl::InvalidArgumentError(
              absl::StrCat(where, ".modifiers: 'target' not a string"));
        }
        ModifierDef def;
        def.group = group_name;
        def.base = m["target"].get<std::string>();
        const std::string stem = absl::StrCat(group_name, "/", def.base);
        if (m.contains("min") && m.contains("max") && m["min"].is_string() &&
            m["max"].is_string()) {
          const std::string lo = m["min"].get<std::string>(), hi = m["max"].get<std::string>();
          def.name = absl::StrCat(stem, "-", lo, "|", hi);
          def.minus = absl::StrCat(stem, "-", lo, ".target");
          def.plus = absl::StrCat(stem, "-", hi, ".target");
        } else {
          def.name = stem;
          def.plus = absl::StrCat(stem, ".target");
        }
        // Modifiers of groups missing from this data folder (face details) are skipped.
        const bool present =
            fs::exists(absl::StrCat(data_dir, "/targets/", def.plus), ec) &&
            (def.minus.empty() || fs::exists(absl::StrCat(data_dir, "/targets/", def.minus), ec));
        if (!present || modifiers.index.count(def.name) > 0) continue;
        modifiers.index[def.name] = static_cast<int>(modifiers.list.size());
        modifiers.list.push_back(std::move(def));
      }
    }
  }
  return modifiers;
}

}  // namespace scape::makehuman_internal
