#include "core/body/bvh.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <numbers>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/body/rotation.h"
#include "core/util/file_io.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDegrees = 180.0 / kPi;
constexpr double kRadiansPerDegree = std::numbers::pi / 180.0;

constexpr const char* kChannelNames[6] = {"Xposition", "Yposition", "Zposition",
                                          "Xrotation", "Yrotation", "Zrotation"};
// The writer's channels: the root's position, then R = Rz(a)·Rx(b)·Ry(c) (RotationToEulerZxy).
constexpr BvhChannel kRootChannels[] = {BvhChannel::kXposition, BvhChannel::kYposition,
                                        BvhChannel::kZposition, BvhChannel::kZrotation,
                                        BvhChannel::kXrotation, BvhChannel::kYrotation};
constexpr BvhChannel kJointChannels[] = {BvhChannel::kZrotation, BvhChannel::kXrotation,
                                         BvhChannel::kYrotation};

// "CHANNELS n name…" for a list of channels.
template <size_t N>
std::string ChannelsLine(const BvhChannel (&channels)[N]) {
  std::string line = absl::StrCat("CHANNELS ", N);
  for (BvhChannel c : channels) absl::StrAppend(&line, " ", BvhChannelName(c));
  return line;
}

struct Token {
  absl::string_view text;
  int line;
};

// A recursive-descent parser over whitespace-separated tokens.
class Parser {
 public:
  Parser(absl::string_view text, absl::string_view source) : source_(source) {
    int line = 1;
    size_t i = 0;
    while (i < text.size()) {
      const char c = text[i];
      if (c == '\n') {
        ++line;
        ++i;
      } else if (c == ' ' || c == '\t' || c == '\r') {
        ++i;
      } else {
        const size_t start = i;
        while (i < text.size() && text[i] != ' ' && text[i] != '\t' && text[i] != '\r' &&
               text[i] != '\n') {
          ++i;
        }
        tokens_.push_back({text.substr(start, i - start), line});
      }
    }
  }

  absl::StatusOr<BvhMotion> Parse() {
    SCAPE_RETURN_IF_ERROR(Expect("HIERARCHY"));
    SCAPE_RETURN_IF_ERROR(Expect("ROOT"));
    SCAPE_RETURN_IF_ERROR(ParseJoint(-1));
    SCAPE_RETURN_IF_ERROR(Expect("MOTION"));
    SCAPE_RETURN_IF_ERROR(Expect("Frames:"));
    double frames = 0;
    SCAPE_RETURN_IF_ERROR(Number(&frames));
    if (frames < 0 || frames != std::floor(frames) || frames > 1e6) {
      return Error("the frame count must be a non-negative integer");
    }
    motion_.num_frames = static_cast<int>(frames);
    SCAPE_RETURN_IF_ERROR(Expect("Frame"));
    SCAPE_RETURN_IF_ERROR(Expect("Time:"));
    SCAPE_RETURN_IF_ERROR(Number(&motion_.frame_time_s));
    motion_.values.resize(static_cast<size_t>(motion_.num_frames) * motion_.num_channels);
    for (double& v : motion_.values) SCAPE_RETURN_IF_ERROR(Number(&v));
    if (pos_ != tokens_.size()) return Error("unexpected values after the last frame");
    return std::move(motion_);
  }

 private:
  absl::Status Error(const std::string& problem) const {
    const int line =
        pos_ < tokens_.size() ? tokens_[pos_].line : (tokens_.empty() ? 1 : tokens_.back().line);
    return absl::InvalidArgumentError(absl::StrCat(source_, ": line ", line, ": ", problem));
  }
  absl::Status Expect(absl::string_view word) {
    if (pos_ >= tokens_.size() || tokens_[pos_].text != word) {
      return Error(absl::StrCat("expected '", word, "'"));
    }
    ++pos_;
    return absl::OkStatus();
  }
  absl::StatusOr<std::string> Word() {
    if (pos_ >= tokens_.size()) return Error("unexpected end of file");
    return std::string(tokens_[pos_++].text);
  }
  absl::Status Number(double* out) {
    if (pos_ >= tokens_.size()) return Error("unexpected end of file, expected a number");
    const absl::string_view t = tokens_[pos_].text;
    const auto r = std::from_chars(t.data(), t.data() + t.size(), *out);
    if (r.ec != std::errc() || r.ptr != t.data() + t.size() || !std::isfinite(*out)) {
      return Error(absl::StrCat("expected a number, found '", t, "'"));
    }
    ++pos_;
    return absl::OkStatus();
  }
  absl::Status Offset(Eigen::Vector3d* offset) {
    SCAPE_RETURN_IF_ERROR(Expect("OFFSET"));
    for (int k = 0; k < 3; ++k) SCAPE_RETURN_IF_ERROR(Number(&(*offset)[k]));
    return absl::OkStatus();
  }
  // After ROOT/JOINT: name { OFFSET … CHANNELS … children }.
  absl::Status ParseJoint(int parent) {
    BvhJoint joint;
    SCAPE_ASSIGN_OR_RETURN(joint.name, Word());
    joint.parent = parent;
    SCAPE_RETURN_IF_ERROR(Expect("{"));
    SCAPE_RETURN_IF_ERROR(Offset(&joint.offset));
    SCAPE_RETURN_IF_ERROR(Expect("CHANNELS"));
    double count = 0;
    SCAPE_RETURN_IF_ERROR(Number(&count));
    if (count < 0 || count > 6 || count != std::floor(count)) {
      return Error("a joint has 0 to 6 channels");
    }
    for (int c = 0; c < static_cast<int>(count); ++c) {
      SCAPE_ASSIGN_OR_RETURN(const std::string name, Word());
      const int type =
          static_cast<int>(std::find(kChannelNames, kChannelNames + 6, name) - kChannelNames);
      if (type == 6) {
        --pos_;
        return Error(absl::StrCat("unknown channel '", name, "'"));
      }
      joint.channels.push_back(static_cast<BvhChannel>(type));
    }
    joint.first_channel = motion_.num_channels;
    motion_.num_channels += static_cast<int>(joint.channels.size());
    const int self = static_cast<int>(motion_.joints.size());
    motion_.joints.push_back(std::move(joint));
    while (true) {
      if (pos_ >= tokens_.size()) return Error("unexpected end of file inside a joint");
      const absl::string_view t = tokens_[pos_].text;
      if (t == "}") {
        ++pos_;
        return absl::OkStatus();
      }
      if (t == "JOINT") {
        ++pos_;
        SCAPE_RETURN_IF_ERROR(ParseJoint(self));
      } else if (t == "End") {
        ++pos_;
        SCAPE_RETURN_IF_ERROR(Expect("Site"));
        SCAPE_RETURN_IF_ERROR(Expect("{"));
        Eigen::Vector3d end;
        SCAPE_RETURN_IF_ERROR(Offset(&end));
        SCAPE_RETURN_IF_ERROR(Expect("}"));
        motion_.joints[self].end_site = end;
      } else {
        return Error(absl::StrCat("expected JOINT, End Site or '}', found '", t, "'"));
      }
    }
  }

  std::string source_;
  std::vector<Token> tokens_;
  size_t pos_ = 0;
  BvhMotion motion_;
};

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
                    Triple(scale_ * (m_ * offset), length_decimals_), "\n", pad, "\t",
                    parent < 0 ? ChannelsLine(kRootChannels) : ChannelsLine(kJointChannels), "\n");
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

const char* BvhChannelName(BvhChannel channel) { return kChannelNames[static_cast<int>(channel)]; }

bool IsBvhRotation(BvhChannel channel) { return static_cast<int>(channel) >= 3; }

int BvhChannelAxis(BvhChannel channel) { return static_cast<int>(channel) % 3; }

Eigen::Matrix3d BvhMotion::LocalRotation(int frame, int j) const {
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  const BvhJoint& joint = joints[j];
  for (size_t c = 0; c < joint.channels.size(); ++c) {
    if (!IsBvhRotation(joint.channels[c])) continue;
    const double degrees = Value(frame, joint.first_channel + static_cast<int>(c));
    r = r * AxisRotation(BvhChannelAxis(joint.channels[c]), degrees * kRadiansPerDegree);
  }
  return r;
}

Eigen::Vector3d BvhMotion::LocalTranslation(int frame, int j) const {
  const BvhJoint& joint = joints[j];
  Eigen::Vector3d t = joint.offset;
  for (size_t c = 0; c < joint.channels.size(); ++c) {
    if (IsBvhRotation(joint.channels[c])) continue;
    t[BvhChannelAxis(joint.channels[c])] += Value(frame, joint.first_channel + static_cast<int>(c));
  }
  return t;
}

absl::StatusOr<BvhMotion> ParseBvh(absl::string_view text, absl::string_view source) {
  return Parser(text, source).Parse();
}

absl::StatusOr<BvhMotion> ReadBvh(const std::string& path) {
  SCAPE_ASSIGN_OR_RETURN(const std::string text, ReadFileBytes(path));
  return ParseBvh(text, path);
}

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
