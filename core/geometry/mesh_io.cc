#include "core/geometry/mesh_io.h"

#include <algorithm>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <optional>
#include <sstream>
#include "absl/strings/string_view.h"

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "core/util/file_io.h"

namespace scape {
namespace {

std::string LowerExtension(const std::string& path) {
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos) return "";
  return absl::AsciiStrToLower(path.substr(dot + 1));
}

absl::Status CheckFaceIndices(const std::string& path, const TriMesh& mesh) {
  const int n = mesh.NumVertices();
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int v = mesh.faces(f, c);
      if (v < 0 || v >= n) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": face ", f, " has vertex index ", v, " outside [0, ", n, ")"));
      }
    }
  }
  return absl::OkStatus();
}

// Parses one OBJ face corner ("7", "7/2", "7//3", "-1/2/3") into a 0-based vertex index.
absl::StatusOr<int> ParseObjCorner(absl::string_view token, int num_vertices) {
  const absl::string_view head = token.substr(0, token.find('/'));
  int index = 0;
  if (!absl::SimpleAtoi(head, &index) || index == 0) {
    return absl::InvalidArgumentError(absl::StrCat("bad face corner '", token, "'"));
  }
  const int resolved = index > 0 ? index - 1 : num_vertices + index;
  if (resolved < 0 || resolved >= num_vertices) {
    return absl::InvalidArgumentError(absl::StrCat("face corner '", token,
                                                   "' refers to a vertex not yet defined (",
                                                   num_vertices, " so far)"));
  }
  return resolved;
}

}  // namespace

absl::StatusOr<ObjMesh> ReadObj(const std::string& path) {
  auto bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> faces;
  ObjMesh result;
  int current_group = -1;
  auto group_index = [&](const std::string& name) {
    auto it = std::find(result.group_names.begin(), result.group_names.end(), name);
    if (it != result.group_names.end()) return static_cast<int>(it - result.group_names.begin());
    result.group_names.push_back(name);
    return static_cast<int>(result.group_names.size()) - 1;
  };
  int line_number = 0;
  std::vector<int> corners;
  for (absl::string_view line : absl::StrSplit(*bytes, '\n')) {
    ++line_number;
    line = absl::StripAsciiWhitespace(line);
    if (line.empty() || line[0] == '#') continue;
    std::vector<absl::string_view> tokens =
        absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    const absl::string_view kind = tokens[0];
    auto error = [&](const std::string& what) {
      return absl::InvalidArgumentError(absl::StrCat(path, ":", line_number, ": ", what));
    };
    if (kind == "v") {
      if (tokens.size() < 4) return error("vertex needs 3 coordinates");
      Eigen::Vector3d p;
      for (int c = 0; c < 3; ++c) {
        if (!absl::SimpleAtod(tokens[1 + c], &p[c]) || !std::isfinite(p[c])) {
          return error(absl::StrCat("bad vertex coordinate '", tokens[1 + c], "'"));
        }
      }
      vertices.push_back(p);
    } else if (kind == "f") {
      if (tokens.size() < 4) return error("face needs at least 3 corners");
      corners.clear();
      for (size_t i = 1; i < tokens.size(); ++i) {
        auto corner = ParseObjCorner(tokens[i], static_cast<int>(vertices.size()));
        if (!corner.ok()) return error(std::string(corner.status().message()));
        corners.push_back(*corner);
      }
      if (current_group < 0) current_group = group_index("");
      for (size_t i = 1; i + 1 < corners.size(); ++i) {
        faces.emplace_back(corners[0], corners[i], corners[i + 1]);
        result.face_group.push_back(current_group);
      }
    } else if (kind == "g" || kind == "o") {
      current_group = group_index(tokens.size() > 1 ? std::string(tokens[1]) : "");
    }
    // vt, vn, s, usemtl, mtllib, l and others carry nothing a triangle mesh needs.
  }
  result.mesh.vertices.resize(static_cast<Eigen::Index>(vertices.size()), 3);
  for (size_t i = 0; i < vertices.size(); ++i) result.mesh.vertices.row(i) = vertices[i];
  result.mesh.faces.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (size_t i = 0; i < faces.size(); ++i) result.mesh.faces.row(i) = faces[i];
  return result;
}

absl::Status WriteObj(const std::string& path, const TriMesh& mesh) {
  std::string out;
  out.reserve(static_cast<size_t>(mesh.NumVertices()) * 64 + mesh.NumFaces() * 24);
  char buf[128];
  for (int v = 0; v < mesh.NumVertices(); ++v) {
    const int n = std::snprintf(buf, sizeof(buf), "v %.17g %.17g %.17g\n", mesh.vertices(v, 0),
                                mesh.vertices(v, 1), mesh.vertices(v, 2));
    out.append(buf, n);
  }
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    const int n = std::snprintf(buf, sizeof(buf), "f %d %d %d\n", mesh.faces(f, 0) + 1,
                                mesh.faces(f, 1) + 1, mesh.faces(f, 2) + 1);
    out.append(buf, n);
  }
  return WriteFileBytes(path, out);
}

namespace {

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

std::optional<PlyType> ParsePlyType(absl::string_view name) {
  if (name == "char" || name == "int8") return PlyType::kInt8;
  if (name == "uchar" || name == "uint8") return PlyType::kUint8;
  if (name == "short" || name == "int16") return PlyType::kInt16;
  if (name == "ushort" || name == "uint16") return PlyType::kUint16;
  if (name == "int" || name == "int32") return PlyType::kInt32;
  if (name == "uint" || name == "uint32") return PlyType::kUint32;
  if (name == "float" || name == "float32") return PlyType::kFloat32;
  if (name == "double" || name == "float64") return PlyType::kFloat64;
  return std::nullopt;
}

int PlyTypeSize(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
    case PlyType::kUint8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUint16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
  }
  return 0;
}

struct PlyProperty {
  std::string name;
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;  // for lists
  PlyType type = PlyType::kFloat32;      // value type (list items for lists)
};

struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> properties;
};

enum class PlyFormat { kAscii, kBinaryLittle, kBinaryBig };

// Reads one binary scalar at `pos` of type `t` as a double, honouring the byte order.
double ReadBinaryScalar(const char* p, PlyType t, bool swap) {
  unsigned char b[8];
  const int n = PlyTypeSize(t);
  std::memcpy(b, p, n);
  if (swap) std::reverse(b, b + n);
  switch (t) {
    case PlyType::kInt8: {
      int8_t v;
      std::memcpy(&v, b, 1);
      return v;
    }
    case PlyType::kUint8:
      return b[0];
    case PlyType::kInt16: {
      int16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case PlyType::kUint16: {
      uint16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case PlyType::kInt32: {
      int32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case PlyType::kUint32: {
      uint32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case PlyType::kFloat32: {
      float v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case PlyType::kFloat64: {
      double v;
      std::memcpy(&v, b, 8);
      return v;
    }
  }
  return 0;
}

// Sequential reader over a PLY body, ascii (whitespace-separated tokens) or binary.
class PlyBodyReader {
 public:
  PlyBodyReader(const std::string& path, const std::string& bytes, size_t offset, int line,
                PlyFormat format)
      : path_(path), bytes_(bytes), pos_(offset), line_(line), format_(format) {}

  absl::StatusOr<double> Next(PlyType t) {
    if (format_ == PlyFormat::kAscii) return NextAscii();
    const int n = PlyTypeSize(t);
    if (pos_ + n > bytes_.size()) {
      return absl::DataLossError(
          absl::StrCat(path_, ": byte offset ", pos_, ": file ends inside the data (truncated?)"));
    }
    const bool swap =
        (format_ == PlyFormat::kBinaryBig) != (std::endian::native == std::endian::big);
    const double v = ReadBinaryScalar(bytes_.data() + pos_, t, swap);
    pos_ += n;
    return v;
  }

  // "line N" for ascii, "byte offset N" for binary: where the last value was read.
  std::string Where() const {
    return format_ == PlyFormat::kAscii ? absl::StrCat("line ", line_)
                                        : absl::StrCat("byte offset ", pos_);
  }

 private:
  absl::StatusOr<double> NextAscii() {
    while (pos_ < bytes_.size() && absl::ascii_isspace(static_cast<unsigned char>(bytes_[pos_]))) {
      if (bytes_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= bytes_.size()) {
      return absl::DataLossError(
          absl::StrCat(path_, ":", line_, ": file ends inside the data (truncated?)"));
    }
    const size_t start = pos_;
    while (pos_ < bytes_.size() && !absl::ascii_isspace(static_cast<unsigned char>(bytes_[pos_]))) {
      ++pos_;
    }
    const absl::string_view token(bytes_.data() + start, pos_ - start);
    double v = 0;
    if (!absl::SimpleAtod(token, &v)) {
      return absl::InvalidArgumentError(
          absl::StrCat(path_, ":", line_, ": bad number '", token, "'"));
    }
    return v;
  }

  const std::string& path_;
  const std::string& bytes_;
  size_t pos_;
  int line_;
  PlyFormat format_;
};

}  // namespace

absl::StatusOr<TriMesh> ReadPly(const std::string& path) {
  auto bytes_or = ReadFileBytes(path);
  if (!bytes_or.ok()) return bytes_or.status();
  const std::string& bytes = *bytes_or;

  // Header: lines up to and including "end_header".
  size_t pos = 0;
  int line_number = 0;
  std::optional<PlyFormat> format;
  std::vector<PlyElement> elements;
  bool ended = false;
  while (pos < bytes.size()) {
    size_t eol = bytes.find('\n', pos);
    if (eol == std::string::npos) eol = bytes.size();
    absl::string_view line(bytes.data() + pos, eol - pos);
    pos = std::min(eol + 1, bytes.size());
    ++line_number;
    line = absl::StripAsciiWhitespace(line);
    auto error = [&](const std::string& what) {
      return absl::InvalidArgumentError(absl::StrCat(path, ":", line_number, ": ", what));
    };
    if (line_number == 1) {
      if (line != "ply") return error("not a PLY file (first line is not 'ply')");
      continue;
    }
    std::vector<absl::string_view> t =
        absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    if (t.empty() || t[0] == "comment" || t[0] == "obj_info") continue;
    if (t[0] == "format") {
      if (t.size() < 3 || t[2] != "1.0") return error("unsupported format line");
      if (t[1] == "ascii")
        format = PlyFormat::kAscii;
      else if (t[1] == "binary_little_endian")
        format = PlyFormat::kBinaryLittle;
      else if (t[1] == "binary_big_endian")
        format = PlyFormat::kBinaryBig;
      else
        return error(absl::StrCat("unknown format '", t[1], "'"));
    } else if (t[0] == "element") {
      int64_t count = 0;
      if (t.size() != 3 || !absl::SimpleAtoi(t[2], &count) || count < 0) {
        return error("element line needs a name and a non-negative count");
      }
      elements.push_back(PlyElement{std::string(t[1]), count, {}});
    } else if (t[0] == "property") {
      if (elements.empty()) return error("property before any element");
      PlyProperty prop;
      if (t.size() == 5 && t[1] == "list") {
        auto ct = ParsePlyType(t[2]);
        auto vt = ParsePlyType(t[3]);
        if (!ct || !vt) return error("unknown list property type");
        if (*ct == PlyType::kFloat32 || *ct == PlyType::kFloat64) {
          return error("list count type must be an integer type");
        }
        prop = PlyProperty{std::string(t[4]), true, *ct, *vt};
      } else if (t.size() == 3) {
        auto vt = ParsePlyType(t[1]);
        if (!vt) return error(absl::StrCat("unknown property type '", t[1], "'"));
        prop = PlyProperty{std::string(t[2]), false, PlyType::kUint8, *vt};
      } else {
        return error("malformed property line");
      }
      elements.back().properties.push_back(prop);
    } else if (t[0] == "end_header") {
      ended = true;
      break;
    } else {
      return error(absl::StrCat("unknown header keyword '", t[0], "'"));
    }
  }
  if (!ended) return absl::InvalidArgumentError(absl::StrCat(path, ": header has no end_header"));
  if (!format) return absl::InvalidArgumentError(absl::StrCat(path, ": header has no format line"));

  TriMesh mesh;
  std::vector<Eigen::Vector3i> faces;
  PlyBodyReader reader(path, bytes, pos, line_number + 1, *format);
  bool have_vertices = false;
  for (const PlyElement& el : elements) {
    const bool is_vertex = el.name == "vertex";
    const bool is_face = el.name == "face";
    int xyz[3] = {-1, -1, -1};
    int index_prop = -1;
    for (int i = 0; i < static_cast<int>(el.properties.size()); ++i) {
      const PlyProperty& p = el.properties[i];
      if (is_vertex && !p.is_list) {
        if (p.name == "x") xyz[0] = i;
        if (p.name == "y") xyz[1] = i;
        if (p.name == "z") xyz[2] = i;
      }
      if (is_face && p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index")) {
        index_prop = i;
      }
    }
    if (is_vertex) {
      if (xyz[0] < 0 || xyz[1] < 0 || xyz[2] < 0) {
        return absl::InvalidArgumentError(absl::StrCat(path, ": vertex element lacks x, y or z"));
      }
      if (el.count > (1 << 28)) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": implausible vertex count ", el.count));
      }
      mesh.vertices.resize(el.count, 3);
      have_vertices = true;
    }
    if (is_face && index_prop < 0) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": face element lacks vertex_indices"));
    }
    std::vector<int> corners;
    for (int64_t r = 0; r < el.count; ++r) {
      for (int i = 0; i < static_cast<int>(el.properties.size()); ++i) {
        const PlyProperty& p = el.properties[i];
        if (!p.is_list) {
          auto v = reader.Next(p.type);
          if (!v.ok()) return v.status();
          for (int c = 0; c < 3; ++c) {
            if (is_vertex && xyz[c] == i) {
              if (!std::isfinite(*v)) {
                return absl::InvalidArgumentError(
                    absl::StrCat(path, ": ", reader.Where(), ": vertex ", r, " is not finite"));
              }
              mesh.vertices(r, c) = *v;
            }
          }
          continue;
        }
        auto count = reader.Next(p.count_type);
        if (!count.ok()) return count.status();
        if (*count < 0 || *count > 1024) {
          return absl::InvalidArgumentError(absl::StrCat(path, ": ", reader.Where(), ": ", el.name,
                                                         " ", r, " has list length ", *count));
        }
        corners.clear();
        for (int k = 0; k < static_cast<int>(*count); ++k) {
          auto v = reader.Next(p.type);
          if (!v.ok()) return v.status();
          corners.push_back(static_cast<int>(*v));
        }
        if (is_face && i == index_prop) {
          if (corners.size() < 3) {
            return absl::InvalidArgumentError(absl::StrCat(path, ": ", reader.Where(), ": face ", r,
                                                           " has fewer than 3 corners"));
          }
          for (size_t k = 1; k + 1 < corners.size(); ++k) {
            faces.emplace_back(corners[0], corners[k], corners[k + 1]);
          }
        }
      }
    }
  }
  if (!have_vertices) return absl::InvalidArgumentError(absl::StrCat(path, ": no vertex element"));
  mesh.faces.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (size_t i = 0; i < faces.size(); ++i) mesh.faces.row(i) = faces[i];
  if (absl::Status s = CheckFaceIndices(path, mesh); !s.ok()) return s;
  return mesh;
}

absl::Status WritePly(const std::string& path, const TriMesh& mesh, bool binary) {
  std::string out =
      absl::StrCat("ply\nformat ", binary ? "binary_little_endian" : "ascii",
                   " 1.0\ncomment scape\nelement vertex ", mesh.NumVertices(),
                   "\nproperty double x\nproperty double y\nproperty double z\n"
                   "element face ",
                   mesh.NumFaces(), "\nproperty list uchar int vertex_indices\nend_header\n");
  if (binary) {
    static_assert(std::endian::native == std::endian::little,
                  "binary PLY writer assumes little endian");
    for (int v = 0; v < mesh.NumVertices(); ++v) {
      for (int c = 0; c < 3; ++c) {
        const double x = mesh.vertices(v, c);
        out.append(reinterpret_cast<const char*>(&x), sizeof(x));
      }
    }
    for (int f = 0; f < mesh.NumFaces(); ++f) {
      out.push_back(static_cast<char>(3));
      for (int c = 0; c < 3; ++c) {
        const int32_t i = mesh.faces(f, c);
        out.append(reinterpret_cast<const char*>(&i), sizeof(i));
      }
    }
  } else {
    char buf[128];
    for (int v = 0; v < mesh.NumVertices(); ++v) {
      const int n = std::snprintf(buf, sizeof(buf), "%.17g %.17g %.17g\n", mesh.vertices(v, 0),
                                  mesh.vertices(v, 1), mesh.vertices(v, 2));
      out.append(buf, n);
    }
    for (int f = 0; f < mesh.NumFaces(); ++f) {
      const int n = std::snprintf(buf, sizeof(buf), "3 %d %d %d\n", mesh.faces(f, 0),
                                  mesh.faces(f, 1), mesh.faces(f, 2));
      out.append(buf, n);
    }
  }
  return WriteFileBytes(path, out);
}

absl::StatusOr<TriMesh> ReadMesh(const std::string& path) {
  const std::string ext = LowerExtension(path);
  if (ext == "ply") return ReadPly(path);
  if (ext == "obj") {
    auto obj = ReadObj(path);
    if (!obj.ok()) return obj.status();
    return std::move(obj->mesh);
  }
  return absl::InvalidArgumentError(
      absl::StrCat(path, ": unknown mesh extension '", ext, "' (expected .obj or .ply)"));
}

absl::Status WriteMesh(const std::string& path, const TriMesh& mesh) {
  const std::string ext = LowerExtension(path);
  if (ext == "ply") return WritePly(path, mesh, /*binary=*/true);
  if (ext == "obj") return WriteObj(path, mesh);
  return absl::InvalidArgumentError(
      absl::StrCat(path, ": unknown mesh extension '", ext, "' (expected .obj or .ply)"));
}

}  // namespace scape
