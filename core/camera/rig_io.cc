#include "core/camera/rig_io.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <exception>
#include <fstream>
#include <initializer_list>
#include <sstream>
#include <utility>
#include <vector>

#include <toml++/toml.h>
#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"
#include "core/util/file_io.h"
#include "core/util/json.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

using nlohmann::json;

// Rotations at most this far from orthonormal (max |RᵀR − I|) are snapped to the nearest one.
constexpr double kSnapTolerance = 1e-4;
// R_ and Rot_ of one camera must agree to this angle, radians.
constexpr double kRotationAgreement = 1e-5;

double OrthogonalityError(const Eigen::Matrix3d& R) {
  return (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
}

// The nearest proper rotation to R (polar factor); R must be close to one.
Eigen::Matrix3d NearestRotation(const Eigen::Matrix3d& R) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0.0) D(2, 2) = -1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

// R snapped to the nearest rotation when it is within kSnapTolerance of one (and exactly a rotation
// to 1e-12 already: unchanged); otherwise an error naming `field`.
absl::StatusOr<Eigen::Matrix3d> SnapRotation(const Eigen::Matrix3d& R, absl::string_view field) {
  if (!R.allFinite()) return absl::InvalidArgumentError(absl::StrCat(field, ": not finite"));
  const double error = OrthogonalityError(R);
  const double det = R.determinant();
  if (error > kSnapTolerance || det < 0.0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: not a proper rotation (max |R^T R - I| = %.3g, det = %.6g)", field, error, det));
  }
  if (error <= 1e-12) return R;
  return NearestRotation(R);
}

// ---------------------------------------------------------------------------------------------
// OpenCV FileStorage.

// File contents ready for cv::FileStorage::MEMORY: no '\r', no byte-order mark, a YAML header
// when the text starts with none of the signatures OpenCV detects formats by.
std::string NormalizeFileStorageText(std::string text) {
  text.erase(std::remove(text.begin(), text.end(), '\r'), text.end());
  if (absl::StartsWith(text, "\xEF\xBB\xBF")) text.erase(0, 3);
  const absl::string_view body = absl::StripLeadingAsciiWhitespace(text);
  if (!absl::StartsWith(body, "%YAML") && !absl::StartsWith(body, "<?xml") &&
      !absl::StartsWith(body, "{")) {
    text = absl::StrCat("%YAML:1.0\n", text);
  } else if (absl::StartsWith(body, "%YAML") && !absl::StartsWith(body, "%YAML:")) {
    // "%YAML 1.2" (the standard spelling) → OpenCV's "%YAML:1.0".
    const size_t eol = body.find('\n');
    text = absl::StrCat("%YAML:1.0", eol == absl::string_view::npos ? "" : body.substr(eol));
  }
  return text;
}

absl::Status OpenFileStorage(const std::string& path, cv::FileStorage* fs) {
  SCAPE_ASSIGN_OR_RETURN(std::string text, ReadFileBytes(path));
  text = NormalizeFileStorageText(std::move(text));
  try {
    if (!fs->open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY)) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": not an OpenCV FileStorage file"));
    }
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": cannot parse: ", e.what()));
  }
  return absl::OkStatus();
}

// The numbers of a matrix node (!!opencv-matrix, row-major) or a plain sequence, with the matrix's
// rows and columns (a sequence is n×1). Fails on anything else.
struct NodeNumbers {
  std::vector<double> values;
  int rows = 0;
  int cols = 0;
};

absl::StatusOr<NodeNumbers> ReadNumbers(const cv::FileNode& node, absl::string_view key) {
  NodeNumbers out;
  try {
    if (node.isSeq()) {
      for (cv::FileNodeIterator it = node.begin(); it != node.end(); ++it) {
        const cv::FileNode item = *it;
        if (!item.isReal() && !item.isInt()) {
          return absl::InvalidArgumentError(absl::StrCat(key, ": expected numbers"));
        }
        out.values.push_back(static_cast<double>(item));
      }
      out.rows = static_cast<int>(out.values.size());
      out.cols = 1;
      return out;
    }
    if (node.isReal() || node.isInt()) {
      out.values = {static_cast<double>(node)};
      out.rows = out.cols = 1;
      return out;
    }
    // A rig's matrices are small: bound the size before FileStorage allocates it (a mangled
    // header can make it read gigabytes).
    if (node.isMap()) {
      const cv::FileNode r = node["rows"], c = node["cols"];
      if (!r.isInt() || !c.isInt() || static_cast<int>(r) < 1 || static_cast<int>(c) < 1 ||
          static_cast<int>(r) > 64 || static_cast<int>(c) > 64)
        return absl::InvalidArgumentError(
            absl::StrCat(key, ": expected a matrix with integer rows and cols in 1..64"));
    }
    cv::Mat m;
    node >> m;
    if (m.empty() || m.channels() != 1) {
      return absl::InvalidArgumentError(absl::StrCat(key, ": expected a matrix"));
    }
    cv::Mat md;
    m.convertTo(md, CV_64F);
    out.rows = md.rows;
    out.cols = md.cols;
    out.values.reserve(md.total());
    for (int r = 0; r < md.rows; ++r) {
      for (int c = 0; c < md.cols; ++c) out.values.push_back(md.at<double>(r, c));
    }
    return out;
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(key, ": cannot read: ", e.what()));
  }
}

// The numbers under `key`, which must hold a vector (1×n or n×1) of one of `sizes` values.
absl::StatusOr<std::vector<double>> ReadVector(const cv::FileStorage& fs, const std::string& key,
                                               std::initializer_list<int> sizes) {
  const cv::FileNode node = fs[key];
  if (node.empty() || node.isNone()) return absl::NotFoundError(absl::StrCat(key, ": missing"));
  SCAPE_ASSIGN_OR_RETURN(NodeNumbers numbers, ReadNumbers(node, key));
  const int n = static_cast<int>(numbers.values.size());
  const bool vector_shaped = numbers.rows == 1 || numbers.cols == 1;
  if (!vector_shaped || std::find(sizes.begin(), sizes.end(), n) == sizes.end()) {
    return absl::InvalidArgumentError(absl::StrCat(key, ": expected ", absl::StrJoin(sizes, " or "),
                                                   " values as 1×n or n×1 (got ", numbers.rows, "×",
                                                   numbers.cols, ")"));
  }
  return std::move(numbers.values);
}

absl::StatusOr<Eigen::Matrix3d> ReadMatrix3(const cv::FileStorage& fs, const std::string& key) {
  const cv::FileNode node = fs[key];
  if (node.empty() || node.isNone()) return absl::NotFoundError(absl::StrCat(key, ": missing"));
  SCAPE_ASSIGN_OR_RETURN(NodeNumbers numbers, ReadNumbers(node, key));
  const bool shape_ok = (numbers.rows == 3 && numbers.cols == 3) ||
                        (numbers.values.size() == 9 && (numbers.rows == 1 || numbers.cols == 1));
  if (!shape_ok) {
    return absl::InvalidArgumentError(
        absl::StrCat(key, ": expected a 3×3 matrix (got ", numbers.rows, "×", numbers.cols, ")"));
  }
  Eigen::Matrix3d m;
  for (int i = 0; i < 9; ++i) m(i / 3, i % 3) = numbers.values[i];
  return m;
}

// An image dimension under `key` (an integer, or a real holding one); nullopt when absent.
absl::StatusOr<std::optional<int>> ReadDimension(const cv::FileStorage& fs,
                                                 const std::string& key) {
  const cv::FileNode node = fs[key];
  if (node.empty() || node.isNone()) return std::optional<int>();
  SCAPE_ASSIGN_OR_RETURN(NodeNumbers numbers, ReadNumbers(node, key));
  if (numbers.values.size() != 1 || numbers.values[0] != std::round(numbers.values[0])) {
    return absl::InvalidArgumentError(absl::StrCat(key, ": expected one integer"));
  }
  return std::optional<int>(static_cast<int>(numbers.values[0]));
}

absl::StatusOr<std::vector<std::string>> ReadNames(const cv::FileStorage& fs) {
  const cv::FileNode node = fs["names"];
  if (node.empty() || node.isNone()) return absl::NotFoundError("names: missing");
  if (!node.isSeq()) return absl::InvalidArgumentError("names: expected a sequence of strings");
  std::vector<std::string> names;
  for (cv::FileNodeIterator it = node.begin(); it != node.end(); ++it) {
    const cv::FileNode item = *it;
    if (item.isString()) {
      names.push_back(static_cast<std::string>(item));
    } else if (item.isInt()) {
      names.push_back(std::to_string(static_cast<int>(item)));
    } else {
      return absl::InvalidArgumentError(
          absl::StrCat("names[", names.size(), "]: expected a string"));
    }
  }
  if (names.empty()) return absl::InvalidArgumentError("names: empty");
  return names;
}

// One camera from the two files; errors are "camera '<name>': <key>: ...".
absl::StatusOr<Camera> ReadOpenCvCamera(const cv::FileStorage& intri, const cv::FileStorage& extri,
                                        const std::string& name,
                                        std::optional<cv::Size> default_size) {
  Camera camera;
  camera.name = name;
  SCAPE_ASSIGN_OR_RETURN(camera.K, ReadMatrix3(intri, "K_" + name));
  SCAPE_ASSIGN_OR_RETURN(std::vector<double> dist, ReadVector(intri, "dist_" + name, {4, 5}));
  for (size_t i = 0; i < dist.size(); ++i) camera.dist[i] = dist[i];

  SCAPE_ASSIGN_OR_RETURN(std::optional<int> height, ReadDimension(intri, "H_" + name));
  SCAPE_ASSIGN_OR_RETURN(std::optional<int> width, ReadDimension(intri, "W_" + name));
  if (!height.has_value()) {
    if (!default_size.has_value()) {
      return absl::NotFoundError(absl::StrCat("H_", name, ": missing and no default size given"));
    }
    height = default_size->height;
  }
  if (!width.has_value()) {
    if (!default_size.has_value()) {
      return absl::NotFoundError(absl::StrCat("W_", name, ": missing and no default size given"));
    }
    width = default_size->width;
  }
  camera.height = *height;
  camera.width = *width;

  const std::string rvec_key = "R_" + name;
  const std::string rot_key = "Rot_" + name;
  std::optional<Eigen::Matrix3d> from_rvec;
  if (const cv::FileNode node = extri[rvec_key]; !node.empty() && !node.isNone()) {
    SCAPE_ASSIGN_OR_RETURN(std::vector<double> rvec, ReadVector(extri, rvec_key, {3}));
    const Eigen::Vector3d w(rvec[0], rvec[1], rvec[2]);
    if (!w.allFinite()) return absl::InvalidArgumentError(absl::StrCat(rvec_key, ": not finite"));
    cv::Mat rmat;
    cv::Rodrigues(cv::Mat(cv::Vec3d(w.x(), w.y(), w.z())), rmat);
    Eigen::Matrix3d R;
    cv::cv2eigen(rmat, R);
    from_rvec = R;
  }
  std::optional<Eigen::Matrix3d> from_rot;
  if (const cv::FileNode node = extri[rot_key]; !node.empty() && !node.isNone()) {
    SCAPE_ASSIGN_OR_RETURN(const Eigen::Matrix3d raw, ReadMatrix3(extri, rot_key));
    SCAPE_ASSIGN_OR_RETURN(from_rot, SnapRotation(raw, rot_key));
  }
  if (from_rvec.has_value() && from_rot.has_value()) {
    const double angle = Eigen::AngleAxisd(from_rvec->transpose() * *from_rot).angle();
    if (!(angle <= kRotationAgreement)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s and %s disagree by %.3g rad (more than %g)", rvec_key, rot_key, angle,
                          kRotationAgreement));
    }
  }
  if (from_rot.has_value()) {
    camera.cam_from_world.rotation = *from_rot;
  } else if (from_rvec.has_value()) {
    camera.cam_from_world.rotation = *from_rvec;
  } else {
    return absl::NotFoundError(absl::StrCat(rvec_key, " / ", rot_key, ": both missing"));
  }
  SCAPE_ASSIGN_OR_RETURN(std::vector<double> t, ReadVector(extri, "T_" + name, {3}));
  camera.cam_from_world.translation = Eigen::Vector3d(t[0], t[1], t[2]);
  return camera;
}

bool IsFileStorageKeyName(absl::string_view name) {
  if (name.empty()) return false;
  for (const char c : name) {
    if (!absl::ascii_isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-') return false;
  }
  return true;
}

cv::Mat ToCvMat(const Eigen::MatrixXd& m) {
  cv::Mat out;
  cv::eigen2cv(m, out);
  return out;
}

// ---------------------------------------------------------------------------------------------
// JSON.

absl::StatusOr<int> JsonInt(const json& object, const std::string& key, const std::string& path) {
  const auto it = object.find(key);
  if (it == object.end()) return absl::InvalidArgumentError(absl::StrCat(path, ": missing"));
  if (!it->is_number_integer()) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": expected an integer (got ", it->dump(), ")"));
  }
  const int64_t value = it->get<int64_t>();
  if (value < 0 || value > (1 << 30)) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": out of range (got ", value, ")"));
  }
  return static_cast<int>(value);
}

absl::StatusOr<Camera> CameraFromJson(const json& j, const std::string& path) {
  if (!j.is_object()) return absl::InvalidArgumentError(absl::StrCat(path, ": expected an object"));
  Camera camera;
  const auto name = j.find("name");
  if (name == j.end() || !name->is_string()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ".name: expected a string"));
  }
  camera.name = name->get<std::string>();
  SCAPE_ASSIGN_OR_RETURN(camera.width, JsonInt(j, "width", path + ".width"));
  SCAPE_ASSIGN_OR_RETURN(camera.height, JsonInt(j, "height", path + ".height"));
  SCAPE_ASSIGN_OR_RETURN(camera.K, MatrixMemberFromJson(j, "K", path, 3, 3));
  SCAPE_ASSIGN_OR_RETURN(const Eigen::VectorXd dist, VectorMemberFromJson(j, "dist", path, {4, 5}));
  camera.dist.head(dist.size()) = dist;
  SCAPE_ASSIGN_OR_RETURN(const Eigen::MatrixXd R, MatrixMemberFromJson(j, "R", path, 3, 3));
  SCAPE_ASSIGN_OR_RETURN(camera.cam_from_world.rotation, SnapRotation(R, path + ".R"));
  SCAPE_ASSIGN_OR_RETURN(camera.cam_from_world.translation,
                         VectorMemberFromJson(j, "t", path, {3}));
  return camera;
}

// ---------------------------------------------------------------------------------------------
// Text blocks (K + [R|t] or P).

struct TextBlock {
  std::string name;
  int line = 0;  // 1-based line of the header
  std::vector<double> numbers;
  bool one_line = false;  // the name and its numbers on one line ("cam0 p00 p01 ... p23")
};

// Fewest numbers after a name for a line to be a one-line camera (a 3×4 P has 12).
constexpr int kOneLineMinNumbers = 12;

// True when `line` is a row of two or more numbers (then they are appended to `numbers`).
bool ParseNumberRow(absl::string_view line, std::vector<double>* numbers) {
  const std::vector<absl::string_view> tokens =
      absl::StrSplit(line, absl::ByAnyChar(" \t,;"), absl::SkipEmpty());
  if (tokens.size() < 2) return false;
  std::vector<double> row;
  row.reserve(tokens.size());
  for (const absl::string_view token : tokens) {
    double value = 0.0;
    if (!absl::SimpleAtod(token, &value)) return false;
    row.push_back(value);
  }
  numbers->insert(numbers->end(), row.begin(), row.end());
  return true;
}

absl::StatusOr<std::vector<TextBlock>> SplitTextBlocks(const std::string& text) {
  std::vector<TextBlock> blocks;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    line = absl::StripAsciiWhitespace(line);
    if (line.empty() || line.front() == '#') continue;
    std::vector<double> row;
    if (ParseNumberRow(line, &row)) {
      if (blocks.empty()) {
        return absl::InvalidArgumentError(
            absl::StrCat("line ", line_number, ": numbers before the first camera name line"));
      }
      if (blocks.back().one_line) {
        return absl::InvalidArgumentError(
            absl::StrCat("line ", line_number, ": numbers after camera '", blocks.back().name,
                         "', which has its numbers on its own line"));
      }
      blocks.back().numbers.insert(blocks.back().numbers.end(), row.begin(), row.end());
      continue;
    }
    // "name n1 n2 ...": a camera on one line when the rest of the line is a row of numbers.
    const size_t space = line.find_first_of(" \t,;");
    if (space != absl::string_view::npos) {
      std::vector<double> rest;
      if (ParseNumberRow(line.substr(space), &rest) &&
          static_cast<int>(rest.size()) >= kOneLineMinNumbers) {
        blocks.push_back(
            TextBlock{std::string(line.substr(0, space)), line_number, std::move(rest), true});
        continue;
      }
    }
    blocks.push_back(TextBlock{std::string(line), line_number, {}});
  }
  if (blocks.empty()) return absl::InvalidArgumentError("no camera blocks");
  return blocks;
}

// K, R, t of P = λ K [R|t] (row-major 12 numbers); K(2,2) = 1, fx, fy > 0, R proper.
absl::Status DecomposeProjection(const std::vector<double>& p, Camera* camera) {
  Eigen::Matrix<double, 3, 4> P;
  for (int i = 0; i < 12; ++i) P(i / 4, i % 4) = p[i];
  if (!P.allFinite()) return absl::InvalidArgumentError("P: not finite");
  const double det = P.leftCols<3>().determinant();
  const double scale = P.leftCols<3>().norm();
  if (!(std::abs(det) > 1e-12 * scale * scale * scale)) {
    return absl::InvalidArgumentError("P: the left 3×3 block is singular");
  }
  // Choose the sign of λ so that det(λ K R) > 0: then positive focal lengths give det R = +1.
  if (det < 0.0) P = -P;
  cv::Mat Pcv = ToCvMat(P), Kcv, Rcv, Ccv;
  try {
    cv::decomposeProjectionMatrix(Pcv, Kcv, Rcv, Ccv);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("P: cannot decompose: ", e.what()));
  }
  Eigen::Matrix3d K, R;
  cv::cv2eigen(Kcv, K);
  cv::cv2eigen(Rcv, R);
  // K R = M is unique up to K → K D, R → D R with D = diag(±1): make K's diagonal positive.
  for (int i = 0; i < 3; ++i) {
    if (K(i, i) < 0.0) {
      K.col(i) *= -1.0;
      R.row(i) *= -1.0;
    }
  }
  const Eigen::Vector3d t = K.inverse() * P.col(3);
  K /= K(2, 2);
  K(1, 0) = K(2, 0) = K(2, 1) = 0.0;
  K(2, 2) = 1.0;
  SCAPE_ASSIGN_OR_RETURN(camera->cam_from_world.rotation, SnapRotation(R, "P: decomposed R"));
  camera->K = K;
  camera->cam_from_world.translation = t;
  camera->dist.setZero();
  return absl::OkStatus();
}

absl::Status ParseKRtBlock(const std::vector<double>& v, Camera* camera) {
  const int num_dist = static_cast<int>(v.size()) - 21;
  for (int i = 0; i < 9; ++i) camera->K(i / 3, i % 3) = v[i];
  camera->dist.setZero();
  for (int i = 0; i < num_dist; ++i) camera->dist[i] = v[9 + i];
  Eigen::Matrix3d R;
  const int rt = 9 + num_dist;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R(r, c) = v[rt + 4 * r + c];
    camera->cam_from_world.translation[r] = v[rt + 4 * r + 3];
  }
  SCAPE_ASSIGN_OR_RETURN(camera->cam_from_world.rotation, SnapRotation(R, "R"));
  return absl::OkStatus();
}

// K (3×3), R (3×3), t (3), each row-major: the one-line layout of 21 numbers.
absl::Status ParseOneLineKRt(const std::vector<double>& v, Camera* camera) {
  Eigen::Matrix3d R;
  for (int i = 0; i < 9; ++i) {
    camera->K(i / 3, i % 3) = v[i];
    R(i / 3, i % 3) = v[9 + i];
  }
  camera->dist.setZero();
  for (int i = 0; i < 3; ++i) camera->cam_from_world.translation[i] = v[18 + i];
  SCAPE_ASSIGN_OR_RETURN(camera->cam_from_world.rotation, SnapRotation(R, "R"));
  return absl::OkStatus();
}

}  // namespace

// -----------------------------------------------------------------------------------------------

// ReadOpenCvRig without its guard against FileStorage's exceptions.
static absl::StatusOr<CameraRig> ReadOpenCvRigNodes(const std::string& intri_yml,
                                                    const std::string& extri_yml,
                                                    std::optional<cv::Size> default_size);

absl::StatusOr<CameraRig> ReadOpenCvRig(const std::string& intri_yml, const std::string& extri_yml,
                                        std::optional<cv::Size> default_size) {
  // FileStorage throws on a node of the wrong kind (a sequence read as a map, ...), and its parser
  // on some malformed text.
  try {
    return ReadOpenCvRigNodes(intri_yml, extri_yml, default_size);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(
        absl::StrCat(intri_yml, " + ", extri_yml, ": not a readable OpenCV rig: ", e.err));
  } catch (const std::exception& e) {  // its parser's own (std::length_error, ...)
    return absl::InvalidArgumentError(
        absl::StrCat(intri_yml, " + ", extri_yml, ": not a readable OpenCV rig: ", e.what()));
  }
}

static absl::StatusOr<CameraRig> ReadOpenCvRigNodes(const std::string& intri_yml,
                                                    const std::string& extri_yml,
                                                    std::optional<cv::Size> default_size) {
  cv::FileStorage intri, extri;
  SCAPE_RETURN_IF_ERROR(OpenFileStorage(intri_yml, &intri));
  SCAPE_RETURN_IF_ERROR(OpenFileStorage(extri_yml, &extri));
  auto names = ReadNames(intri);
  if (!names.ok()) return Prefixed(intri_yml, names.status());
  CameraRig rig;
  for (const std::string& name : *names) {
    auto camera = ReadOpenCvCamera(intri, extri, name, default_size);
    if (!camera.ok()) {
      return Prefixed(absl::StrCat(intri_yml, " + ", extri_yml, ": camera '", name, "'"),
                      camera.status());
    }
    rig.cameras.push_back(*std::move(camera));
  }
  if (const cv::FileNode node = extri["up"]; !node.empty() && !node.isNone()) {
    auto up = ReadVector(extri, "up", {3});
    if (!up.ok()) return Prefixed(extri_yml, up.status());
    rig.up = Eigen::Vector3d((*up)[0], (*up)[1], (*up)[2]);
  }
  SCAPE_RETURN_IF_ERROR(Prefixed(absl::StrCat(intri_yml, " + ", extri_yml), rig.Validate()));
  return rig;
}

absl::Status WriteOpenCvRig(const CameraRig& rig, const std::string& intri_yml,
                            const std::string& extri_yml) {
  SCAPE_RETURN_IF_ERROR(rig.Validate());
  for (const Camera& camera : rig.cameras) {
    if (!IsFileStorageKeyName(camera.name)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "camera '", camera.name, "': name: OpenCV FileStorage keys allow only [A-Za-z0-9_-]"));
    }
  }
  std::string intri_text, extri_text;
  try {
    const int flags = cv::FileStorage::WRITE | cv::FileStorage::MEMORY;
    cv::FileStorage intri(intri_yml, flags), extri(extri_yml, flags);
    intri << "names"
          << "[";
    extri << "names"
          << "[";
    for (const Camera& camera : rig.cameras) {
      intri << camera.name;
      extri << camera.name;
    }
    intri << "]";
    extri << "]";
    for (const Camera& camera : rig.cameras) {
      const std::string& n = camera.name;
      intri << "K_" + n << ToCvMat(camera.K);
      intri << "dist_" + n << ToCvMat(camera.dist.transpose());
      intri << "H_" + n << camera.height;
      intri << "W_" + n << camera.width;
      cv::Mat rvec;
      cv::Rodrigues(ToCvMat(camera.cam_from_world.rotation), rvec);
      extri << "R_" + n << rvec;
      extri << "Rot_" + n << ToCvMat(camera.cam_from_world.rotation);
      extri << "T_" + n << ToCvMat(camera.cam_from_world.translation);
    }
    extri << "up" << ToCvMat(rig.up);
    intri_text = intri.releaseAndGetString();
    extri_text = extri.releaseAndGetString();
  } catch (const cv::Exception& e) {
    return absl::InternalError(
        absl::StrCat(intri_yml, " + ", extri_yml, ": OpenCV FileStorage: ", e.what()));
  }
  SCAPE_RETURN_IF_ERROR(WriteFileBytes(intri_yml, intri_text));
  return WriteFileBytes(extri_yml, extri_text);
}

std::string RigToJsonString(const CameraRig& rig) {
  json out;
  out["up"] = JsonArray(rig.up);
  json cameras = json::array();
  for (const Camera& c : rig.cameras) {
    json j;
    j["name"] = c.name;
    j["width"] = c.width;
    j["height"] = c.height;
    j["K"] = JsonArray(c.K);
    j["dist"] = JsonArray(c.dist);
    j["R"] = JsonArray(c.cam_from_world.rotation);
    j["t"] = JsonArray(c.cam_from_world.translation);
    cameras.push_back(std::move(j));
  }
  out["cameras"] = std::move(cameras);
  return out.dump(2);
}

absl::StatusOr<CameraRig> RigFromJsonString(const std::string& text) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("rig JSON: cannot parse: ", e.what()));
  }
  if (!root.is_object()) return absl::InvalidArgumentError("rig JSON: expected an object");
  CameraRig rig;
  if (root.contains("up")) {
    SCAPE_ASSIGN_OR_RETURN(rig.up, VectorMemberFromJson(root, "up", "", {3}));
  }
  const auto cameras = root.find("cameras");
  if (cameras == root.end() || !cameras->is_array()) {
    return absl::InvalidArgumentError("cameras: expected an array");
  }
  for (size_t i = 0; i < cameras->size(); ++i) {
    SCAPE_ASSIGN_OR_RETURN(Camera camera,
                           CameraFromJson((*cameras)[i], absl::StrCat("cameras[", i, "]")));
    rig.cameras.push_back(std::move(camera));
  }
  SCAPE_RETURN_IF_ERROR(rig.Validate());
  return rig;
}

absl::Status WriteRigJson(const CameraRig& rig, const std::string& path) {
  SCAPE_RETURN_IF_ERROR(Prefixed(path, rig.Validate()));
  return WriteFileBytes(path, RigToJsonString(rig) + "\n");
}

absl::StatusOr<CameraRig> ReadRigJson(const std::string& path) {
  SCAPE_ASSIGN_OR_RETURN(const std::string text, ReadFileBytes(path));
  auto rig = RigFromJsonString(text);
  if (!rig.ok()) return Prefixed(path, rig.status());
  return rig;
}

absl::Status ProjectionRigOptions::Validate() const {
  if (!std::isfinite(unit_scale) || !(unit_scale > 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("ProjectionRigOptions.unit_scale: must be > 0 (got ", unit_scale, ")"));
  }
  if (up.has_value() && (!up->allFinite() || !(up->norm() > 0.0))) {
    return absl::InvalidArgumentError("ProjectionRigOptions.up: must be finite and non-zero");
  }
  if (width <= 0 || height <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("ProjectionRigOptions.", width <= 0 ? "width" : "height",
                     ": image size must be > 0 (got ", width, "x", height, ")"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<Camera>> ReadProjectionCameras(const std::string& path) {
  SCAPE_ASSIGN_OR_RETURN(const std::string text, ReadFileBytes(path));
  auto blocks = SplitTextBlocks(text);
  if (!blocks.ok()) return Prefixed(path, blocks.status());
  std::vector<Camera> cameras;
  for (const TextBlock& block : *blocks) {
    Camera camera;
    camera.name = block.name;
    const int n = static_cast<int>(block.numbers.size());
    absl::Status status;
    if (n == 12) {
      status = DecomposeProjection(block.numbers, &camera);
    } else if (block.one_line && n == 21) {
      status = ParseOneLineKRt(block.numbers, &camera);
    } else if (block.one_line) {
      status = absl::InvalidArgumentError(
          absl::StrCat("expected 12 numbers (3×4 P) or 21 (K, R, t) after the name; got ", n));
    } else if (n == 21 || n == 23 || n == 25 || n == 26) {
      status = ParseKRtBlock(block.numbers, &camera);
    } else {
      status = absl::InvalidArgumentError(
          absl::StrCat("expected 12 numbers (3×4 P) or 21, 23, 25 or 26 (K, 0/2/4/5 distortion "
                       "coefficients, [R|t]); got ",
                       n));
    }
    if (!status.ok()) {
      return Prefixed(absl::StrCat(path, ":", block.line, ": camera '", block.name, "'"), status);
    }
    for (const Camera& other : cameras) {
      if (other.name == camera.name)
        return absl::InvalidArgumentError(
            absl::StrCat(path, ":", block.line, ": camera '", block.name, "' given twice"));
    }
    cameras.push_back(std::move(camera));
  }
  return cameras;
}

absl::StatusOr<CameraRig> ReadProjectionRig(const std::string& path,
                                            const ProjectionRigOptions& options,
                                            Similarity3* world_from_file) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  CameraRig file_rig;
  SCAPE_ASSIGN_OR_RETURN(file_rig.cameras, ReadProjectionCameras(path));
  for (Camera& camera : file_rig.cameras) {
    camera.width = options.width;
    camera.height = options.height;
  }

  Similarity3 sim;
  sim.scale = options.unit_scale;
  if (options.up.has_value()) {
    sim.rotation =
        Eigen::Quaterniond::FromTwoVectors(options.up->normalized(), Eigen::Vector3d::UnitZ())
            .toRotationMatrix();
  }
  if (options.center_horizontally) {
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const Camera& camera : file_rig.cameras) centroid += sim.Apply(camera.Center());
    centroid /= file_rig.NumCameras();
    sim.translation = Eigen::Vector3d(-centroid.x(), -centroid.y(), 0.0);
  }
  SCAPE_ASSIGN_OR_RETURN(CameraRig rig, TransformRig(file_rig, sim));
  rig.up = Eigen::Vector3d::UnitZ();
  SCAPE_RETURN_IF_ERROR(Prefixed(path, rig.Validate()));
  if (world_from_file != nullptr) *world_from_file = sim;
  return rig;
}

// ---------------------------------------------------------------------------------------------
// Pose2Sim's Calib.toml.

namespace {

// The numbers of a TOML array (nested arrays flattened, row-major), or an error naming `key`.
absl::StatusOr<std::vector<double>> TomlNumbers(const toml::table& camera, const std::string& key,
                                                size_t count) {
  const toml::array* array = camera[key].as_array();
  if (array == nullptr) return absl::InvalidArgumentError(key + ": missing or not an array");
  std::vector<double> numbers;
  for (const toml::node& element : *array) {
    if (const toml::array* row = element.as_array(); row != nullptr) {
      for (const toml::node& x : *row) {
        const std::optional<double> v = x.value<double>();
        if (!v) return absl::InvalidArgumentError(key + ": expected numbers");
        numbers.push_back(*v);
      }
      continue;
    }
    const std::optional<double> v = element.value<double>();
    if (!v) return absl::InvalidArgumentError(key + ": expected numbers");
    numbers.push_back(*v);
  }
  if (numbers.size() != count)
    return absl::InvalidArgumentError(
        absl::StrCat(key, ": expected ", count, " numbers, got ", numbers.size()));
  for (const double x : numbers)
    if (!std::isfinite(x)) return absl::InvalidArgumentError(key + ": not finite");
  return numbers;
}

absl::StatusOr<Camera> ReadPose2SimCamera(const toml::table& t, const std::string& section) {
  Camera camera;
  camera.name = t["name"].value_or(section);
  if (t["fisheye"].value_or(false))
    return absl::InvalidArgumentError("fisheye: the fisheye lens model is not supported");
  SCAPE_ASSIGN_OR_RETURN(const std::vector<double> size, TomlNumbers(t, "size", 2));
  camera.width = static_cast<int>(std::lround(size[0]));
  camera.height = static_cast<int>(std::lround(size[1]));
  SCAPE_ASSIGN_OR_RETURN(const std::vector<double> k, TomlNumbers(t, "matrix", 9));
  for (int i = 0; i < 9; ++i) camera.K(i / 3, i % 3) = k[i];
  const toml::array* d = t["distortions"].as_array();
  const size_t num_dist = d == nullptr ? 0 : d->size();
  if (num_dist != 0 && num_dist != 4 && num_dist != 5)
    return absl::InvalidArgumentError(
        absl::StrCat("distortions: expected 4 or 5 numbers (k1 k2 p1 p2 [k3]), got ", num_dist));
  if (num_dist > 0) {
    SCAPE_ASSIGN_OR_RETURN(const std::vector<double> dist, TomlNumbers(t, "distortions", num_dist));
    for (size_t i = 0; i < num_dist; ++i) camera.dist[static_cast<int>(i)] = dist[i];
  }
  SCAPE_ASSIGN_OR_RETURN(const std::vector<double> r, TomlNumbers(t, "rotation", 3));
  SCAPE_ASSIGN_OR_RETURN(const std::vector<double> tr, TomlNumbers(t, "translation", 3));
  cv::Mat rmat;
  cv::Rodrigues(cv::Mat(cv::Vec3d(r[0], r[1], r[2])), rmat);
  cv::cv2eigen(rmat, camera.cam_from_world.rotation);
  camera.cam_from_world.translation = Eigen::Vector3d(tr[0], tr[1], tr[2]);
  return camera;
}

}  // namespace

absl::StatusOr<CameraRig> ReadPose2SimRig(const std::string& path) {
  SCAPE_ASSIGN_OR_RETURN(const std::string text, ReadFileBytes(path));
  toml::table root;
  try {
    root = toml::parse(text, path);
  } catch (const toml::parse_error& e) {
    const toml::source_position at = e.source().begin;
    return absl::InvalidArgumentError(absl::StrCat(path, ":", at.line, ":", at.column,
                                                   ": not TOML: ", std::string(e.description())));
  }
  CameraRig rig;
  for (const auto& [key, node] : root) {
    const std::string section(key.str());
    if (section == "metadata") continue;
    const toml::table* table = node.as_table();
    if (table == nullptr) continue;
    auto camera = ReadPose2SimCamera(*table, section);
    if (!camera.ok()) return Prefixed(absl::StrCat(path, ": [", section, "]"), camera.status());
    rig.cameras.push_back(*std::move(camera));
  }
  if (rig.cameras.empty())
    return absl::InvalidArgumentError(path + ": no camera sections (expected [name] tables)");
  SCAPE_RETURN_IF_ERROR(Prefixed(path, rig.Validate()));
  return rig;
}

}  // namespace scape
