#include "core/capture/bvh.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/util/file_io.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDegrees = 180.0 / kPi;

// `angle` plus the multiple of 2π that brings it nearest `reference`.
double Unwrap(double angle, double reference) {
  return angle + 2 * kPi * std::round((reference - angle) / (2 * kPi));
}

Eigen::Vector3d UnwrapAll(const Eigen::Vector3d& angles, const Eigen::Vector3d& reference) {
  return {Unwrap(angles[0], reference[0]), Unwrap(angles[1], reference[1]),
          Unwrap(angles[2], reference[2])};
}

std::string BvhName(const std::string& name) {
  std::string out = name;
  for (char& c : out) {
    if (std::isspace(static_cast<unsigned char>(c)) || c == '{' || c == '}') c = '_';
  }
  return out;
}

std::string Triple(const Eigen::Vector3d& v, int decimals) {
  return absl::StrFormat("%.*f %.*f %.*f", decimals, v.x(), decimals, v.y(), decimals, v.z());
}

class BvhWriter {
 public:
  BvhWriter(const Skeleton& skeleton, const Eigen::Matrix3d& file_from_project, double scale)
      : skeleton_(skeleton),
        m_(file_from_project),
        scale_(scale),
        // Lengths to 10 nm whatever the unit (6 decimals in centimetres), angles to 1e-6°.
        length_decimals_(std::clamp(static_cast<int>(std::ceil(8 - std::log10(scale))), 6, 12)) {}

  // The HIERARCHY section; fills order_ with the joints in the file's (depth-first) order.
  void Hierarchy(const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& rest_joints,
                 std::string* out) {
    absl::StrAppend(out, "HIERARCHY\n");
    Node(0, rest_joints, 0, out);
  }

  // One MOTION line: the root's position, then every joint's Euler angles in order_.
  void Frame(const BodyParams& params, std::vector<Eigen::Vector3d>* previous, std::string* out) {
    const SkeletonPose pose = skeleton_.Pose(params);
    absl::StrAppend(
        out, Triple(scale_ * (m_ * pose.joint_positions.row(0).transpose()), length_decimals_));
    for (size_t i = 0; i < order_.size(); ++i) {
      const int j = order_[i];
      const Eigen::Matrix3d r = m_ * pose.local_rotations[j] * m_.transpose();
      (*previous)[i] = RotationToEulerZxy(r, (*previous)[i]);
      const Eigen::Vector3d& e = (*previous)[i];
      absl::StrAppend(out, " ", Triple(kDegrees * e, 6));
    }
    absl::StrAppend(out, "\n");
  }

  const std::vector<int>& order() const { return order_; }

 private:
  void Node(int j, const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& rest, int depth,
            std::string* out) {
    order_.push_back(j);
    const std::string pad(depth, '\t');
    const int parent = skeleton_.joint(j).parent;
    const Eigen::Vector3d offset =
        parent < 0 ? Eigen::Vector3d::Zero()
                   : Eigen::Vector3d((rest.row(j) - rest.row(parent)).transpose());
    absl::StrAppend(out, pad, parent < 0 ? "ROOT " : "JOINT ", BvhName(skeleton_.joint(j).name),
                    "\n", pad, "{\n", pad, "\tOFFSET ",
                    Triple(scale_ * (m_ * offset), length_decimals_), "\n", pad,
                    parent < 0 ? "\tCHANNELS 6 Xposition Yposition Zposition "
                                 "Zrotation Xrotation Yrotation\n"
                               : "\tCHANNELS 3 Zrotation Xrotation Yrotation\n");
    const std::vector<int>& children = skeleton_.Children(j);
    for (int c : children) Node(c, rest, depth + 1, out);
    if (children.empty()) {
      const Eigen::Vector3d stub = 0.5 * offset;
      absl::StrAppend(out, pad, "\tEnd Site\n", pad, "\t{\n", pad, "\t\tOFFSET ",
                      Triple(scale_ * (m_ * stub), length_decimals_), "\n", pad, "\t}\n");
    }
    absl::StrAppend(out, pad, "}\n");
  }

  const Skeleton& skeleton_;
  Eigen::Matrix3d m_;
  double scale_;
  int length_decimals_;
  std::vector<int> order_;
};

}  // namespace

absl::Status BvhOptions::Validate() const {
  if (!(std::isfinite(units_per_metre) && units_per_metre > 0))
    return absl::InvalidArgumentError("BvhOptions.units_per_metre must be finite and > 0");
  if (axes != BvhAxes::kYUp && axes != BvhAxes::kZUp)
    return absl::InvalidArgumentError("BvhOptions.axes is not a BvhAxes value");
  return absl::OkStatus();
}

Eigen::Vector3d RotationToEulerZxy(const Eigen::Matrix3d& r, const Eigen::Vector3d& previous) {
  // R = Rz(a)·Rx(b)·Ry(c): row 2 is (−cos b·sin c, sin b, cos b·cos c), column 1 is
  // (−sin a·cos b, cos a·cos b, sin b).
  const double cos_b = std::hypot(r(2, 0), r(2, 2));
  const double b = std::atan2(r(2, 1), cos_b);
  if (cos_b < 1e-7) {
    // Gimbal lock: only a + c (b = +90°) or a − c (b = −90°) is determined.
    const double c = previous[2];
    const double sum = std::atan2(r(1, 0), r(0, 0));
    const double a = b > 0 ? sum - c : sum + c;
    return {Unwrap(a, previous[0]), Unwrap(b, previous[1]), c};
  }
  const double a = std::atan2(-r(0, 1), r(1, 1));
  const double c = std::atan2(-r(2, 0), r(2, 2));
  // The other decomposition of the same rotation: (a + π, π − b, c + π).
  const Eigen::Vector3d first = UnwrapAll({a, b, c}, previous);
  const Eigen::Vector3d second = UnwrapAll({a + kPi, kPi - b, c + kPi}, previous);
  return (first - previous).squaredNorm() <= (second - previous).squaredNorm() ? first : second;
}

absl::StatusOr<std::string> BvhString(
    const Skeleton& skeleton,
    const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& rest_joints,
    const std::vector<BodyParams>& frames, double frame_time_s, const BvhOptions& options) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  const int nj = skeleton.NumJoints();
  if (nj == 0) return absl::InvalidArgumentError("BVH: the skeleton has no joints");
  if (rest_joints.rows() != nj) {
    return absl::InvalidArgumentError(absl::StrCat("BVH: rest_joints has ", rest_joints.rows(),
                                                   " rows; the skeleton has ", nj, " joints"));
  }
  for (int j = 0; j < nj; ++j) {
    if (!rest_joints.row(j).allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("BVH: rest_joints row ", j, " ('",
                                                     skeleton.joint(j).name, "') is not finite"));
    }
  }
  if (!(std::isfinite(frame_time_s) && frame_time_s > 0))
    return absl::InvalidArgumentError("BVH: frame_time_s must be finite and > 0 seconds");
  for (size_t f = 0; f < frames.size(); ++f) {
    BodyParams pose_only;
    pose_only.transl = frames[f].transl;
    pose_only.global_orient = frames[f].global_orient;
    pose_only.body_pose = frames[f].body_pose;
    const absl::Status s = skeleton.CheckParams(pose_only, 0);
    if (!s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("BVH: frames[", f, "]: ", s.message()));
    }
  }

  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  if (options.axes == BvhAxes::kYUp) m << -1, 0, 0, 0, 0, 1, 0, 1, 0;
  // The skeleton's rest joints are replaced by the subject's, so that Pose() moves its bones.
  std::vector<Joint> joints = skeleton.joints();
  for (int j = 0; j < nj; ++j) joints[j].rest_position = rest_joints.row(j).transpose();
  SCAPE_ASSIGN_OR_RETURN(const Skeleton subject, Skeleton::Create(std::move(joints)));

  BvhWriter writer(subject, m, options.units_per_metre);
  std::string out;
  writer.Hierarchy(rest_joints, &out);
  absl::StrAppend(&out, "MOTION\nFrames: ", frames.size(), "\n",
                  absl::StrFormat("Frame Time: %.9g\n", frame_time_s));
  std::vector<Eigen::Vector3d> previous(writer.order().size(), Eigen::Vector3d::Zero());
  for (const BodyParams& frame : frames) writer.Frame(frame, &previous, &out);
  return out;
}

absl::Status WriteBvh(const std::string& path, const Skeleton& skeleton,
                      const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& rest_joints,
                      const std::vector<BodyParams>& frames, double frame_time_s,
                      const BvhOptions& options) {
  absl::StatusOr<std::string> text =
      BvhString(skeleton, rest_joints, frames, frame_time_s, options);
  if (!text.ok()) {
    return absl::Status(text.status().code(), absl::StrCat(path, ": ", text.status().message()));
  }
  return WriteFileBytes(path, *text);
}

}  // namespace scape
