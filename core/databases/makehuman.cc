#include "core/databases/makehuman.h"

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <numbers>
#include <utility>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/string_view.h"
#include "core/body/human_skeleton.h"
#include "core/body/rotation.h"
#include "core/geometry/mesh_io.h"
#include "core/geometry/mesh_ops.h"
#include "core/util/log.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kMetresPerUnit = 0.1;   // MakeHuman works in decimetres
constexpr double kBodyDensity = 1000.0;  // kg/m³, for "mass"

// The project's body frame from MakeHuman's (+Y up, facing +Z, left +X): (x, y, z) → (−x, z, y).
Eigen::Matrix3d BodyFromMakeHuman() {
  Eigen::Matrix3d a;
  a << -1, 0, 0, 0, 0, 1, 0, 1, 0;
  return a;
}

// The body frame from MakeHuman's BVH frame (Z up, facing −Y, left +X): (X, Y, Z) → (−X, −Y, Z).
Eigen::Matrix3d BodyFromBvh() { return Eigen::Vector3d(-1, -1, 1).asDiagonal(); }

// Deterministic random numbers (the standard distributions differ between library versions).
double Uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }
double Uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * Uniform01(rng);
}
double Normal(std::mt19937_64& rng) {
  const double u1 = 1.0 - Uniform01(rng);  // (0, 1]
  const double u2 = Uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}
double ClampedNormal(std::mt19937_64& rng, double mean, double sd, double lo, double hi) {
  return std::clamp(mean + sd * Normal(rng), lo, hi);
}

absl::StatusOr<std::string> ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open: ", std::strerror(errno)));
  std::string bytes;
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) return absl::DataLossError(absl::StrCat(path, ": cannot determine the size"));
  bytes.resize(static_cast<size_t>(size));
  in.seekg(0, std::ios::beg);
  in.read(bytes.data(), size);
  if (!in) return absl::DataLossError(absl::StrCat(path, ": read failed"));
  return bytes;
}

absl::StatusOr<json> ReadJson(const std::string& path) {
  SCAPE_ASSIGN_OR_RETURN(std::string text, ReadFileBytes(path));
  try {
    return json::parse(text);
  } catch (const json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": invalid JSON: ", e.what()));
  }
}

// A MakeHuman target: sparse offsets of the base mesh's vertices (MakeHuman frame, decimetres).
struct Target {
  std::vector<int32_t> index;
  std::vector<float> delta;  // 3 per index
};

const char* SkipBlanks(const char* p, const char* end) {
  while (p < end && (*p == ' ' || *p == '\t' || *p == '\r')) ++p;
  return p;
}

// Parses "index dx dy dz" lines ('#' starts a comment line) without per-line streams.
absl::StatusOr<Target> ParseTarget(const std::string& path, int num_vertices) {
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

// Linear interpolation weights of a value in [0, 1] between min (0), average (0.5) and max (1).
std::array<double, 3> MinAverageMax(double v) {
  if (v < 0.5) return {1.0 - 2.0 * v, 2.0 * v, 0.0};
  return {0.0, 2.0 - 2.0 * v, 2.0 * v - 1.0};
}

// Weights of baby (1 year), child (10), young (25) and old (90 years) for MakeHuman's age value.
std::array<double, 4> AgeWeights(double a) {
  if (a < 0.1875) return {1.0 - a / 0.1875, a / 0.1875, 0.0, 0.0};
  if (a < 0.5) {
    const double child = (0.5 - a) / (0.5 - 0.1875);
    return {0.0, child, 1.0 - child, 0.0};
  }
  return {0.0, 0.0, 2.0 - 2.0 * a, 2.0 * a - 1.0};
}

// A modifier other than the macros: a target pair (value in [−1, 1]) or one target ([0, 1]).
struct ModifierDef {
  std::string name;   // "<group>/<target>-<min>|<max>" or "<group>/<target>"
  std::string group;  // "measure", "armslegs", …
  std::string base;   // "<target>", e.g. "l-upperarm-fat"
  std::string minus;  // relative target path for negative values; empty when one-sided
  std::string plus;   // relative target path for positive values (or the single target)
};

// The bones that drive our joints (in HumanPart order); the pelvis "driver" is the bone whose head
// is the pelvis joint (the root bone itself rotates the whole body).
constexpr std::array<const char*, kNumHumanParts> kDriverBones = {
    "spine05",      "spine03",      "neck01",       "upperarm01.L", "lowerarm01.L",
    "wrist.L",      "upperarm01.R", "lowerarm01.R", "wrist.R",      "upperleg01.L",
    "lowerleg01.L", "foot.L",       "upperleg01.R", "lowerleg01.R", "foot.R"};

// BVH parsing
// ---------------------------------------------------------------------------------------

struct BvhToken {
  absl::string_view text;
  int line;
};

struct BvhJoint {
  std::string name;
  int parent = -1;
  std::vector<int> channels;  // 0..2 = X/Y/Z position, 3..5 = X/Y/Z rotation
  int first_channel = 0;
};

class BvhParser {
 public:
  BvhParser(std::string path, const std::string& text) : path_(std::move(path)) {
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
        tokens_.push_back({absl::string_view(text).substr(start, i - start), line});
      }
    }
  }

  absl::Status Parse() {
    SCAPE_RETURN_IF_ERROR(Expect("HIERARCHY"));
    SCAPE_RETURN_IF_ERROR(Expect("ROOT"));
    SCAPE_RETURN_IF_ERROR(ParseJoint(-1));
    SCAPE_RETURN_IF_ERROR(Expect("MOTION"));
    SCAPE_RETURN_IF_ERROR(Expect("Frames:"));
    double frames = 0;
    SCAPE_RETURN_IF_ERROR(Number(&frames));
    if (frames < 1 || frames != std::floor(frames) || frames > 1e6) {
      return Error("the frame count must be a positive integer");
    }
    num_frames_ = static_cast<int>(frames);
    SCAPE_RETURN_IF_ERROR(Expect("Frame"));
    SCAPE_RETURN_IF_ERROR(Expect("Time:"));
    double frame_time = 0;
    SCAPE_RETURN_IF_ERROR(Number(&frame_time));
    values_.resize(static_cast<size_t>(num_frames_) * num_channels_);
    for (double& v : values_) SCAPE_RETURN_IF_ERROR(Number(&v));
    if (pos_ != tokens_.size()) return Error("unexpected values after the last frame");
    return absl::OkStatus();
  }

  const std::vector<BvhJoint>& joints() const { return joints_; }
  int num_frames() const { return num_frames_; }
  // The joint's local rotation (BVH frame) in a frame: the rotation channels multiplied in order.
  Eigen::Matrix3d LocalRotation(int frame, int j) const {
    Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
    const BvhJoint& joint = joints_[j];
    for (size_t c = 0; c < joint.channels.size(); ++c) {
      if (joint.channels[c] < 3) continue;
      const double deg =
          values_[static_cast<size_t>(frame) * num_channels_ + joint.first_channel + c];
      r = r * AxisRotation(joint.channels[c] - 3, deg * kDeg);
    }
    return r;
  }

 private:
  absl::Status Error(const std::string& problem) const {
    const int line =
        pos_ < tokens_.size() ? tokens_[pos_].line : (tokens_.empty() ? 1 : tokens_.back().line);
    return absl::InvalidArgumentError(absl::StrCat(path_, ": line ", line, ": ", problem));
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
  absl::Status Offset() {
    SCAPE_RETURN_IF_ERROR(Expect("OFFSET"));
    double v;
    for (int k = 0; k < 3; ++k) SCAPE_RETURN_IF_ERROR(Number(&v));
    return absl::OkStatus();
  }
  // After ROOT/JOINT: name { OFFSET … CHANNELS … children }.
  absl::Status ParseJoint(int parent) {
    BvhJoint joint;
    SCAPE_ASSIGN_OR_RETURN(joint.name, Word());
    joint.parent = parent;
    SCAPE_RETURN_IF_ERROR(Expect("{"));
    SCAPE_RETURN_IF_ERROR(Offset());
    SCAPE_RETURN_IF_ERROR(Expect("CHANNELS"));
    double count = 0;
    SCAPE_RETURN_IF_ERROR(Number(&count));
    if (count < 0 || count > 6 || count != std::floor(count)) {
      return Error("a joint has 0 to 6 channels");
    }
    for (int c = 0; c < static_cast<int>(count); ++c) {
      SCAPE_ASSIGN_OR_RETURN(const std::string name, Word());
      static const char* const kNames[6] = {"Xposition", "Yposition", "Zposition",
                                            "Xrotation", "Yrotation", "Zrotation"};
      const int type = static_cast<int>(std::find(kNames, kNames + 6, name) - kNames);
      if (type == 6) {
        --pos_;
        return Error(absl::StrCat("unknown channel '", name, "'"));
      }
      joint.channels.push_back(type);
    }
    joint.first_channel = num_channels_;
    num_channels_ += static_cast<int>(joint.channels.size());
    const int self = static_cast<int>(joints_.size());
    joints_.push_back(std::move(joint));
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
        SCAPE_RETURN_IF_ERROR(Offset());
        SCAPE_RETURN_IF_ERROR(Expect("}"));
      } else {
        return Error(absl::StrCat("expected JOINT, End Site or '}', found '", t, "'"));
      }
    }
  }

  std::string path_;
  std::vector<BvhToken> tokens_;
  size_t pos_ = 0;
  std::vector<BvhJoint> joints_;
  int num_channels_ = 0;
  int num_frames_ = 0;
  std::vector<double> values_;
};

// A sampled pose in our DOFs, before clamping into the limits.
class PoseSampler {
 public:
  PoseSampler(const Skeleton& skeleton, std::mt19937_64& rng)
      : skeleton_(skeleton), rng_(rng), pose_(Eigen::VectorXd::Zero(skeleton.NumPoseDofs())) {}

  // Sets DOF `k` of joint `j` (in the joint's DOF order) to `deg` degrees.
  void Set(int j, int k, double deg) { pose_[skeleton_.DofOffset(j) + k] = deg * kDeg; }
  double U(double lo, double hi) { return Uniform(rng_, lo, hi); }
  double N(double sd) { return sd * Normal(rng_); }

  // Side sign: +1 for the left, −1 for the right (left arm raise = +y, forward swing = −z, elbow
  // flexion = −z; left hip abduction = +y).
  static double Side(int s) { return s == 0 ? 1.0 : -1.0; }
  static int Upper(int s) { return s == 0 ? kLeftUpperArm : kRightUpperArm; }
  static int Thigh(int s) { return s == 0 ? kLeftThigh : kRightThigh; }

  // Shoulder: raise in the frontal plane, forward swing, twist; elbow flexion and twist (degrees).
  void Arm(int s, double raise, double forward, double twist, double flex, double forearm_twist) {
    const double side = Side(s);
    Set(Upper(s), 0, side * twist);
    Set(Upper(s), 1, side * raise);
    Set(Upper(s), 2, -side * forward);
    Set(Upper(s) + 1, 0, -side * flex);
    Set(Upper(s) + 1, 1, side * forearm_twist);
    Set(Upper(s) + 2, 0, N(15));
    Set(Upper(s) + 2, 1, N(8));
  }
  // Hip flexion (forward +), abduction, rotation; knee flexion (+); ankle dorsiflexion (+).
  void Leg(int s, double flex, double abduct, double rotate, double knee, double ankle) {
    const double side = Side(s);
    Set(Thigh(s), 0, flex);
    Set(Thigh(s), 1, side * abduct);
    Set(Thigh(s), 2, side * rotate);
    Set(Thigh(s) + 1, 0, -knee);
    Set(Thigh(s) + 2, 0, ankle);
    Set(Thigh(s) + 2, 1, N(5));
  }
  // Chest forward bend (+), side bend, twist; head nod (+ forward), tilt, turn.
  void Spine(double bend, double side, double twist, double nod, double tilt, double turn) {
    Set(kChest, 0, -bend);
    Set(kChest, 1, side);
    Set(kChest, 2, twist);
    Set(kHead, 0, -nod);
    Set(kHead, 1, tilt);
    Set(kHead, 2, turn);
  }

  Eigen::VectorXd Finish() {
    skeleton_.ClampToLimits(&pose_);
    return pose_;
  }

 private:
  const Skeleton& skeleton_;
  std::mt19937_64& rng_;
  Eigen::VectorXd pose_;
};

// Random values are drawn one declaration at a time: the order of evaluation of function arguments
// is unspecified, and the poses must not depend on the compiler.
Eigen::VectorXd SampleBodyPose(const Skeleton& skeleton, std::mt19937_64& rng) {
  PoseSampler p(skeleton, rng);
  const double kind = p.U(0, 1);
  if (kind < 0.25) {  // arm raises and swings
    for (int s = 0; s < 2; ++s) {
      const double raise = p.U(-30, 100), forward = p.U(-40, 90), twist = p.U(-45, 45),
                   flex = p.U(0, 130), forearm = p.U(-60, 60);
      p.Arm(s, raise, forward, twist, flex, forearm);
      const double hip = p.N(8), abduct = p.U(-5, 15), rotate = p.N(10), knee = p.U(0, 15),
                   ankle = p.N(8);
      p.Leg(s, hip, abduct, rotate, knee, ankle);
    }
    const double bend = p.N(8), side = p.N(6), twist = p.N(12), nod = p.N(12), tilt = p.N(8),
                 turn = p.N(20);
    p.Spine(bend, side, twist, nod, tilt, turn);
  } else if (kind < 0.45) {  // walking and running
    const double phase = p.U(0, 2 * std::numbers::pi), amp = p.U(15, 40), run = p.U(0, 1);
    for (int s = 0; s < 2; ++s) {
      const double ph = phase + s * std::numbers::pi;
      const double knee = 5 + (40 + 50 * run) * (0.5 + 0.5 * std::sin(ph + 1.2));
      const double abduct = p.U(0, 6), rotate = p.N(5), ankle = 10 * std::cos(ph) + p.N(5);
      p.Leg(s, amp * std::sin(ph), abduct, rotate, knee, ankle);
      // The arm swings with the opposite leg.
      const double raise = p.U(0, 15), twist = p.N(10), flex = p.U(10, 30 + 60 * run),
                   forearm = p.N(20);
      p.Arm(s, raise, -1.2 * amp * std::sin(ph), twist, flex, forearm);
    }
    const double bend = p.U(0, 10) * run, side = p.N(3), nod = p.N(8), tilt = p.N(5),
                 turn = p.N(15);
    p.Spine(bend, side, 0.3 * amp * std::sin(phase), nod, tilt, turn);
  } else if (kind < 0.60) {  // crouching and squatting
    const double hip = p.U(30, 115);
    for (int s = 0; s < 2; ++s) {
      const double flex = hip + p.N(6), abduct = p.U(0, 20), rotate = p.U(-10, 25),
                   knee = std::min(150.0, flex * p.U(0.8, 1.3)), ankle = p.U(0, 30);
      p.Leg(s, flex, abduct, rotate, knee, ankle);
      const double raise = p.U(-10, 40), forward = p.U(0, 90), twist = p.N(20), elbow = p.U(0, 100),
                   forearm = p.N(30);
      p.Arm(s, raise, forward, twist, elbow, forearm);
    }
    const double bend = p.U(0, 30), side = p.N(5), twist = p.N(10), nod = p.U(-10, 30),
                 tilt = p.N(5), turn = p.N(20);
    p.Spine(bend, side, twist, nod, tilt, turn);
  } else if (kind < 0.75) {  // bending and twisting
    for (int s = 0; s < 2; ++s) {
      const double raise = p.U(-20, 60), forward = p.U(-30, 60), twist = p.N(20), flex = p.U(0, 90),
                   forearm = p.N(30);
      p.Arm(s, raise, forward, twist, flex, forearm);
      const double hip = p.N(8), abduct = p.U(0, 10), rotate = p.N(10), knee = p.U(0, 20),
                   ankle = p.N(8);
      p.Leg(s, hip, abduct, rotate, knee, ankle);
    }
    const double bend = p.U(-25, 30), side = p.U(-30, 30), twist = p.U(-45, 45), nod = p.U(-40, 40),
                 tilt = p.U(-30, 30), turn = p.U(-60, 60);
    p.Spine(bend, side, twist, nod, tilt, turn);
  } else if (kind < 0.90) {  // one leg raised or kicking, arms free
    const int lifted = p.U(0, 1) < 0.5 ? 0 : 1;
    for (int s = 0; s < 2; ++s) {
      if (s == lifted) {
        const double hip = p.U(20, 110), abduct = p.U(-5, 35), rotate = p.N(15), knee = p.U(0, 130),
                     ankle = p.U(-40, 25);
        p.Leg(s, hip, abduct, rotate, knee, ankle);
      } else {
        const double hip = p.U(-20, 10), abduct = p.U(0, 10), rotate = p.N(8), knee = p.U(0, 25),
                     ankle = p.N(8);
        p.Leg(s, hip, abduct, rotate, knee, ankle);
      }
      const double raise = p.U(-20, 90), forward = p.U(-30, 80), twist = p.N(25),
                   flex = p.U(0, 110), forearm = p.N(30);
      p.Arm(s, raise, forward, twist, flex, forearm);
    }
    const double bend = p.U(-10, 25), side = p.N(8), twist = p.N(15), nod = p.N(15), tilt = p.N(10),
                 turn = p.N(25);
    p.Spine(bend, side, twist, nod, tilt, turn);
  } else {  // every DOF within the central part of its range
    for (int j = 1; j < skeleton.NumJoints(); ++j) {
      const Joint& joint = skeleton.joint(j);
      for (size_t k = 0; k < joint.dofs.size(); ++k) {
        const double lo = joint.dofs[k].min_angle, hi = joint.dofs[k].max_angle;
        const double mid = std::clamp(0.0, lo, hi);
        const double angle = Uniform(rng, mid + 0.6 * (lo - mid), mid + 0.6 * (hi - mid));
        p.Set(j, static_cast<int>(k), angle / kDeg);
      }
    }
  }
  return p.Finish();
}

// Per-vertex influences in compressed rows.
struct SkinWeights {
  std::vector<int> offset;  // #V + 1
  std::vector<int> bone;
  std::vector<double> weight;
};

}  // namespace

absl::Status MakeHumanOptions::Validate() const {
  if (data_dir.empty()) return absl::InvalidArgumentError("MakeHumanOptions.data_dir is empty");
  if (pose_count < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("MakeHumanOptions.pose_count = ", pose_count, ", must be >= 1"));
  }
  if (shape_subjects < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("MakeHumanOptions.shape_subjects = ", shape_subjects, ", must be >= 1"));
  }
  return absl::OkStatus();
}

double MakeHumanAgeYears(double age_value) {
  const double a = std::clamp(age_value, 0.0, 1.0);
  return a < 0.5 ? 1.0 + 48.0 * a : 25.0 + 130.0 * (a - 0.5);
}

double MakeHumanAgeValue(double years) {
  const double a = years < 25.0 ? (years - 1.0) / 48.0 : 0.5 + (years - 25.0) / 130.0;
  return std::clamp(a, 0.0, 1.0);
}

namespace makehuman_internal {

struct Data {
  std::string data_dir;
  Vertices base;  // every vertex of base.obj (body, helpers, joint cubes), MakeHuman frame, dm
  Faces faces;    // the body's triangles
  int num_body = 0;
  std::vector<std::vector<int>> joint_vertices;  // per rig joint, its vertex group
  std::vector<std::string> bone_names;           // parents first
  std::vector<int> bone_parent, bone_head, bone_part;
  std::map<std::string, int> bone_index;
  std::array<int, kNumHumanParts> driver{};
  int root_bone = 0;
  std::array<int, 2> hand_tip{};  // finger3-1.L/R (hand direction)
  std::array<int, 2> clavicle{};  // clavicle.L/R: ancestors of the upper arms in the chest part
  SkinWeights weights;
  std::vector<ModifierDef> modifiers;
  std::map<std::string, int> modifier_index;
  std::vector<MakeHumanPose> bvh_poses;
  Database template_db;
  Skeleton skeleton;
  MakeHumanBody template_body;

  mutable std::mutex mutex;
  mutable std::map<std::string, std::shared_ptr<const Target>> cache;

  // The target at `relative` (under targets/), parsed once; nullptr when the file does not exist
  // and `optional`.
  absl::StatusOr<std::shared_ptr<const Target>> GetTarget(const std::string& relative,
                                                          bool optional) const {
    std::lock_guard<std::mutex> lock(mutex);
    if (auto it = cache.find(relative); it != cache.end()) {
      if (it->second == nullptr && !optional) {
        return absl::NotFoundError(
            absl::StrCat(data_dir, "/targets/", relative, ": target file not found"));
      }
      return it->second;
    }
    const std::string path = absl::StrCat(data_dir, "/targets/", relative);
    std::error_code ec;
    if (!fs::exists(path, ec)) {
      if (!optional) return absl::NotFoundError(absl::StrCat(path, ": target file not found"));
      cache[relative] = nullptr;
      return std::shared_ptr<const Target>();
    }
    SCAPE_ASSIGN_OR_RETURN(Target t, ParseTarget(path, static_cast<int>(base.rows())));
    auto shared = std::make_shared<const Target>(std::move(t));
    cache[relative] = shared;
    return shared;
  }
};

}  // namespace makehuman_internal

using makehuman_internal::Data;

MakeHumanGenerator::MakeHumanGenerator(std::unique_ptr<Data> data) : data_(std::move(data)) {}
MakeHumanGenerator::MakeHumanGenerator(MakeHumanGenerator&&) noexcept = default;
MakeHumanGenerator& MakeHumanGenerator::operator=(MakeHumanGenerator&&) noexcept = default;
MakeHumanGenerator::~MakeHumanGenerator() = default;

const Database& MakeHumanGenerator::Template() const { return data_->template_db; }
const Skeleton& MakeHumanGenerator::TemplateSkeleton() const { return data_->skeleton; }
const MakeHumanBody& MakeHumanGenerator::TemplateBody() const { return data_->template_body; }
int MakeHumanGenerator::NumBones() const { return static_cast<int>(data_->bone_names.size()); }
const std::string& MakeHumanGenerator::BoneName(int b) const { return data_->bone_names[b]; }
int MakeHumanGenerator::BoneParent(int b) const { return data_->bone_parent[b]; }
int MakeHumanGenerator::BonePart(int b) const { return data_->bone_part[b]; }
const std::vector<MakeHumanPose>& MakeHumanGenerator::BvhPoses() const { return data_->bvh_poses; }

std::vector<std::string> MakeHumanGenerator::ModifierNames() const {
  std::vector<std::string> names;
  for (const ModifierDef& m : data_->modifiers) names.push_back(m.name);
  return names;
}

namespace {

// Reads the body of base.obj: all vertices (MakeHuman frame) and the `body` group's triangles,
// which must use exactly the vertices 0 … n−1.
absl::Status LoadBaseMesh(const std::string& path, Vertices* base, Faces* faces, int* num_body) {
  SCAPE_ASSIGN_OR_RETURN(ObjMesh obj, ReadObj(path));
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
  *num_body = max_index + 1;
  faces->resize(static_cast<int>(rows.size()), 3);
  std::vector<char> used(*num_body, 0);
  for (size_t i = 0; i < rows.size(); ++i) {
    faces->row(static_cast<int>(i)) = obj.mesh.faces.row(rows[i]);
    for (int c = 0; c < 3; ++c) used[obj.mesh.faces(rows[i], c)] = 1;
  }
  for (int v = 0; v < *num_body; ++v) {
    if (!used[v]) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": vertex ", v, " is not used by group 'body' although vertex ",
                       max_index, " is (the body must be the first vertices)"));
    }
  }
  *base = std::move(obj.mesh.vertices);
  return absl::OkStatus();
}

absl::Status LoadSkeleton(const std::string& path, Data* d) {
  SCAPE_ASSIGN_OR_RETURN(const json doc, ReadJson(path));
  if (!doc.is_object() || !doc.contains("bones") || !doc["bones"].is_object() ||
      !doc.contains("joints") || !doc["joints"].is_object()) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": expected objects 'bones' and 'joints'"));
  }
  std::map<std::string, int> joint_index;
  const int nv = static_cast<int>(d->base.rows());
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
    joint_index[name] = static_cast<int>(d->joint_vertices.size());
    d->joint_vertices.push_back(std::move(group));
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
    d->bone_index[raw[i].name] = static_cast<int>(d->bone_names.size());
    d->bone_names.push_back(raw[i].name);
    d->bone_head.push_back(raw[i].head);
    d->bone_parent.push_back(raw[i].parent.empty() ? -1 : d->bone_index.at(raw[i].parent));
  }
  d->root_bone = 0;
  // Driving bones and parts: a bone belongs to the part of its nearest driving ancestor.
  d->bone_part.assign(d->bone_names.size(), -1);
  for (int p = 0; p < kNumHumanParts; ++p) {
    const auto it = d->bone_index.find(kDriverBones[p]);
    if (it == d->bone_index.end()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": bone '", kDriverBones[p],
                                                     "' (our joint '", HumanJoints()[p].name,
                                                     "') not found"));
    }
    d->driver[p] = it->second;
    d->bone_part[it->second] = p;
  }
  for (size_t b = 0; b < d->bone_names.size(); ++b) {
    if (d->bone_part[b] >= 0) continue;
    d->bone_part[b] = d->bone_parent[b] < 0 ? kPelvis : d->bone_part[d->bone_parent[b]];
  }
  const char* const tips[2] = {"finger3-1.L", "finger3-1.R"};
  for (int s = 0; s < 2; ++s) {
    const auto it = d->bone_index.find(tips[s]);
    if (it == d->bone_index.end()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": bone '", tips[s], "' not found"));
    }
    d->hand_tip[s] = it->second;
  }
  const char* const clavicles[2] = {"clavicle.L", "clavicle.R"};
  for (int s = 0; s < 2; ++s) {
    const auto it = d->bone_index.find(clavicles[s]);
    bool ancestor = false;
    if (it != d->bone_index.end()) {
      const int arm = d->driver[s == 0 ? kLeftUpperArm : kRightUpperArm];
      for (int b = d->bone_parent[arm]; b >= 0; b = d->bone_parent[b]) ancestor |= b == it->second;
    }
    if (!ancestor || d->bone_part[it->second] != kChest) {
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": bone '", clavicles[s], "' ",
          it == d->bone_index.end() ? "not found" : "is not an ancestor of the upper arm in the chest"));
    }
    d->clavicle[s] = it->second;
  }
  return absl::OkStatus();
}

absl::Status LoadWeights(const std::string& path, Data* d) {
  SCAPE_ASSIGN_OR_RETURN(const json doc, ReadJson(path));
  if (!doc.is_object() || !doc.contains("weights") || !doc["weights"].is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": expected an object 'weights'"));
  }
  const int nv = d->num_body;
  const int total = static_cast<int>(d->base.rows());
  std::vector<std::vector<std::pair<int, double>>> per_vertex(nv);
  for (const auto& [name, list] : doc["weights"].items()) {
    const auto it = d->bone_index.find(name);
    if (it == d->bone_index.end()) {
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
  SkinWeights& sw = d->weights;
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
  return absl::OkStatus();
}

absl::Status LoadModifiers(const std::string& data_dir, Data* d) {
  struct File {
    const char* name;
    bool required;
  };
  const File files[] = {{"modeling_modifiers.json", true},
                        {"measurement_modifiers.json", true},
                        {"bodyshapes_modifiers.json", false}};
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
        if (!present || d->modifier_index.count(def.name) > 0) continue;
        d->modifier_index[def.name] = static_cast<int>(d->modifiers.size());
        d->modifiers.push_back(std::move(def));
      }
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<MakeHumanPose>> LoadBvh(const std::string& path, const std::string& stem,
                                                   const Data& d) {
  SCAPE_ASSIGN_OR_RETURN(const std::string text, ReadFileBytes(path));
  BvhParser parser(path, text);
  SCAPE_RETURN_IF_ERROR(parser.Parse());
  const std::vector<BvhJoint>& joints = parser.joints();
  const int nb = static_cast<int>(d.bone_names.size());
  std::vector<int> bvh_of_bone(nb, -1);
  int matched = 0;
  for (size_t j = 0; j < joints.size(); ++j) {
    const auto it = d.bone_index.find(joints[j].name);
    if (it != d.bone_index.end()) {
      bvh_of_bone[it->second] = static_cast<int>(j);
      ++matched;
    }
  }
  if (bvh_of_bone[d.root_bone] < 0 || matched < nb / 2) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": only ", matched, " of its joints are bones of the default skeleton (root '",
        d.bone_names[d.root_bone], "' ", bvh_of_bone[d.root_bone] < 0 ? "missing" : "present",
        ")"));
  }
  const Eigen::Matrix3d s = BodyFromBvh();
  std::vector<MakeHumanPose> poses;
  for (int f = 0; f < parser.num_frames(); ++f) {
    // World rotations of the BVH joints (BVH rest frames are world-aligned), then those of our
    // bones (a bone without a BVH joint follows its parent), then locals.
    std::vector<Eigen::Matrix3d> bvh_world(joints.size());
    for (size_t j = 0; j < joints.size(); ++j) {
      const Eigen::Matrix3d local = parser.LocalRotation(f, static_cast<int>(j));
      bvh_world[j] = joints[j].parent < 0 ? local : bvh_world[joints[j].parent] * local;
    }
    std::vector<Eigen::Matrix3d> world(nb);
    MakeHumanPose pose;
    pose.name = parser.num_frames() == 1 ? absl::StrCat("bvh/", stem)
                                         : absl::StrFormat("bvh/%s/%03d", stem, f);
    pose.bone_rotations.resize(nb);
    for (int b = 0; b < nb; ++b) {
      const int p = d.bone_parent[b];
      const Eigen::Matrix3d parent_world = p < 0 ? Eigen::Matrix3d::Identity() : world[p];
      world[b] =
          bvh_of_bone[b] >= 0 ? Eigen::Matrix3d(s * bvh_world[bvh_of_bone[b]] * s) : parent_world;
      pose.bone_rotations[b] = parent_world.transpose() * world[b];
    }
    poses.push_back(std::move(pose));
  }
  return poses;
}

}  // namespace

absl::StatusOr<MakeHumanGenerator> MakeHumanGenerator::Load(const std::string& data_dir) {
  const auto t0 = std::chrono::steady_clock::now();
  auto d = std::make_unique<Data>();
  d->data_dir = data_dir;
  std::error_code ec;
  if (!fs::is_directory(data_dir, ec)) {
    return absl::NotFoundError(absl::StrCat(data_dir, ": MakeHuman data folder not found"));
  }
  SCAPE_RETURN_IF_ERROR(
      LoadBaseMesh(absl::StrCat(data_dir, "/3dobjs/base.obj"), &d->base, &d->faces, &d->num_body));
  SCAPE_RETURN_IF_ERROR(LoadSkeleton(absl::StrCat(data_dir, "/rigs/default.mhskel"), d.get()));
  SCAPE_RETURN_IF_ERROR(LoadWeights(absl::StrCat(data_dir, "/rigs/default_weights.mhw"), d.get()));
  SCAPE_RETURN_IF_ERROR(LoadModifiers(data_dir, d.get()));

  // The shipped poses, by file name.
  const std::string poses_dir = absl::StrCat(data_dir, "/poses");
  if (fs::is_directory(poses_dir, ec)) {
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(poses_dir, ec)) {
      if (entry.path().extension() == ".bvh") files.push_back(entry.path());
    }
    std::sort(files.begin(), files.end());
    for (const fs::path& file : files) {
      SCAPE_ASSIGN_OR_RETURN(std::vector<MakeHumanPose> poses,
                             LoadBvh(file.string(), file.stem().string(), *d));
      for (auto& p : poses) d->bvh_poses.push_back(std::move(p));
    }
  } else {
    CoreLog().warn("makehuman: {} not found; no BVH poses", poses_dir);
  }

  // The template: the neutral subject.
  MakeHumanGenerator gen(std::move(d));
  Data& data = *gen.data_;
  SCAPE_ASSIGN_OR_RETURN(data.template_body, gen.MakeBody(NeutralSubject()));
  const MakeHumanBody& body = data.template_body;
  std::vector<Joint> joints = HumanJoints();
  for (int j = 0; j < kNumHumanParts; ++j) joints[j].rest_position = body.joints.row(j).transpose();
  // Arm joints: turn the T-pose arm direction (left −X, right +X) onto the rest arm's direction;
  // the elbow's z axis (flexion) then turns about the arm onto the elbow's hinge (normal to the
  // upper arm and the forearm).
  for (int s = 0; s < 2; ++s) {
    const int upper = s == 0 ? kLeftUpperArm : kRightUpperArm;
    const Eigen::Vector3d t_pose(s == 0 ? -1.0 : 1.0, 0.0, 0.0);
    const Eigen::Vector3d hand_tip = body.bone_heads.row(data.hand_tip[s]).transpose();
    const Eigen::Vector3d ends[3] = {joints[upper + 1].rest_position,
                                     joints[upper + 2].rest_position, hand_tip};
    Eigen::Vector3d dir[3];
    for (int k = 0; k < 3; ++k) {
      dir[k] = (ends[k] - joints[upper + k].rest_position).normalized();
      joints[upper + k].frame =
          Eigen::Quaterniond::FromTwoVectors(t_pose, dir[k]).normalized().toRotationMatrix();
    }
    Eigen::Matrix3d& elbow = joints[upper + 1].frame;
    Eigen::Vector3d hinge = dir[0].cross(dir[1]);
    if (hinge.norm() > 0.1) {
      if (hinge.dot(elbow.col(2)) < 0) hinge = -hinge;
      const Eigen::Vector3d x = elbow.col(0);
      const Eigen::Vector3d z = (hinge - hinge.dot(x) * x).normalized();
      elbow.col(2) = z;
      elbow.col(1) = z.cross(x);
    }
  }
  SCAPE_ASSIGN_OR_RETURN(data.skeleton, Skeleton::Create(joints));

  Database& db = data.template_db;
  db.name = "makehuman";
  db.source = absl::StrCat("MakeHuman (CC0) data at ", data_dir,
                           ": hm08 base mesh, macro/measure/limb targets, default rig, ",
                           data.bvh_poses.size(), " BVH poses");
  db.template_mesh.vertices = body.vertices;
  db.template_mesh.faces = data.faces;
  db.joints = joints;
  // Part weights: the bones' weights summed per part (rows already sum to 1).
  const int nv = data.num_body;
  Eigen::MatrixXd part_weight = Eigen::MatrixXd::Zero(nv, kNumHumanParts);
  for (int v = 0; v < nv; ++v) {
    for (int k = data.weights.offset[v]; k < data.weights.offset[v + 1]; ++k) {
      part_weight(v, data.bone_part[data.weights.bone[k]]) += data.weights.weight[k];
    }
  }
  std::vector<Eigen::Triplet<double>> triplets;
  for (int v = 0; v < nv; ++v) {
    for (int p = 0; p < kNumHumanParts; ++p) {
      if (part_weight(v, p) > 0) triplets.emplace_back(v, p, part_weight(v, p));
    }
  }
  db.skin_weights.resize(nv, kNumHumanParts);
  db.skin_weights.setFromTriplets(triplets.begin(), triplets.end());
  db.skin_weights.makeCompressed();
  db.face_part.resize(data.faces.rows());
  for (int f = 0; f < data.faces.rows(); ++f) {
    Eigen::RowVectorXd sum = Eigen::RowVectorXd::Zero(kNumHumanParts);
    for (int c = 0; c < 3; ++c) sum += part_weight.row(data.faces(f, c));
    Eigen::Index best;
    sum.maxCoeff(&best);
    db.face_part[f] = static_cast<int>(best);
  }
  CoreLog().info(
      "makehuman: loaded {} ({} vertices, {} bones, {} modifiers, {} BVH poses) in {:.2f} s",
      data_dir, nv, data.bone_names.size(), data.modifiers.size(), data.bvh_poses.size(),
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  return gen;
}

// Subjects -------------------------------------------------------------------------------------

namespace {

// The subject's base mesh: every vertex (body, helpers, joint cubes) with the subject's targets
// applied, MakeHuman frame and units.
absl::StatusOr<Vertices> MorphBase(const Data& d, const MakeHumanSubject& subject) {
  // Validate.
  const std::pair<const char*, double> unit[] = {
      {"gender", subject.gender},           {"age", subject.age},
      {"muscle", subject.muscle},           {"weight", subject.weight},
      {"height", subject.height},           {"proportions", subject.proportions},
      {"breast_size", subject.breast_size}, {"breast_firmness", subject.breast_firmness}};
  for (const auto& [name, v] : unit) {
    if (!(v >= 0.0 && v <= 1.0)) {
      return absl::InvalidArgumentError(
          absl::StrCat("MakeHuman subject: ", name, " = ", v, " is not in [0, 1]"));
    }
  }
  const double race[3] = {subject.african, subject.asian, subject.caucasian};
  const char* const race_names[3] = {"african", "asian", "caucasian"};
  double race_sum = 0;
  for (int r = 0; r < 3; ++r) {
    if (!(race[r] >= 0.0) || !std::isfinite(race[r])) {
      return absl::InvalidArgumentError(absl::StrCat("MakeHuman subject: ", race_names[r], " = ",
                                                     race[r], " must be finite and >= 0"));
    }
    race_sum += race[r];
  }
  if (race_sum <= 0) {
    return absl::InvalidArgumentError(
        "MakeHuman subject: african + asian + caucasian must be positive");
  }

  // Weighted targets. The race, universal and height targets exist for every combination; the
  // others may be missing (e.g. no baby proportions, no average cup with average firmness).
  struct Weighted {
    std::string file;
    double weight;
    bool optional;
  };
  std::vector<Weighted> targets;
  const char* const genders[2] = {"female", "male"};
  const double gender_w[2] = {1.0 - subject.gender, subject.gender};
  const char* const ages[4] = {"baby", "child", "young", "old"};
  const std::array<double, 4> age_w = AgeWeights(subject.age);
  const char* const levels[3] = {"min", "average", "max"};
  const std::array<double, 3> muscle_w = MinAverageMax(subject.muscle);
  const std::array<double, 3> weight_w = MinAverageMax(subject.weight);
  const std::array<double, 3> cup_w = MinAverageMax(subject.breast_size);
  const std::array<double, 3> firm_w = MinAverageMax(subject.breast_firmness);
  const double height_w[2] = {std::max(0.0, 1.0 - 2.0 * subject.height),
                              std::max(0.0, 2.0 * subject.height - 1.0)};
  const char* const heights[2] = {"minheight", "maxheight"};
  const double prop_w[2] = {std::max(0.0, 1.0 - 2.0 * subject.proportions),
                            std::max(0.0, 2.0 * subject.proportions - 1.0)};
  const char* const props[2] = {"uncommonproportions", "idealproportions"};
  for (int g = 0; g < 2; ++g) {
    for (int a = 0; a < 4; ++a) {
      const double ga = gender_w[g] * age_w[a];
      if (ga <= 0) continue;
      for (int r = 0; r < 3; ++r) {
        targets.push_back(
            {absl::StrCat("macrodetails/", race_names[r], "-", genders[g], "-", ages[a], ".target"),
             ga * race[r] / race_sum, false});
      }
      for (int m = 0; m < 3; ++m) {
        for (int w = 0; w < 3; ++w) {
          const double gamw = ga * muscle_w[m] * weight_w[w];
          if (gamw <= 0) continue;
          const std::string combo = absl::StrCat(genders[g], "-", ages[a], "-", levels[m],
                                                 "muscle-", levels[w], "weight");
          targets.push_back(
              {absl::StrCat("macrodetails/universal-", combo, ".target"), gamw, false});
          for (int h = 0; h < 2; ++h) {
            targets.push_back(
                {absl::StrCat("macrodetails/height/", combo, "-", heights[h], ".target"),
                 gamw * height_w[h], false});
            targets.push_back(
                {absl::StrCat("macrodetails/proportions/", combo, "-", props[h], ".target"),
                 gamw * prop_w[h], true});
          }
          if (g == 1) continue;  // breast targets are female only
          for (int c = 0; c < 3; ++c) {
            for (int f = 0; f < 3; ++f) {
              targets.push_back({absl::StrCat("breast/", combo, "-", levels[c], "cup-", levels[f],
                                              "firmness.target"),
                                 gamw * cup_w[c] * firm_w[f], true});
            }
          }
        }
      }
    }
  }
  for (const auto& [name, value] : subject.modifiers) {
    const auto it = d.modifier_index.find(name);
    if (it == d.modifier_index.end()) {
      return absl::InvalidArgumentError(absl::StrCat("MakeHuman subject: modifiers[\"", name,
                                                     "\"]: no such modifier in ", d.data_dir));
    }
    const ModifierDef& m = d.modifiers[it->second];
    const double lo = m.minus.empty() ? 0.0 : -1.0;
    if (!(value >= lo && value <= 1.0)) {
      return absl::InvalidArgumentError(absl::StrCat("MakeHuman subject: modifiers[\"", name,
                                                     "\"] = ", value, " is not in [", lo, ", 1]"));
    }
    if (value > 0) targets.push_back({m.plus, value, false});
    if (value < 0) targets.push_back({m.minus, -value, false});
  }

  // Morph every vertex (body, helpers, joint cubes).
  Vertices v = d.base;
  for (const Weighted& target : targets) {
    if (target.weight < 1e-9) continue;
    SCAPE_ASSIGN_OR_RETURN(const std::shared_ptr<const Target> t,
                           d.GetTarget(target.file, target.optional));
    if (t == nullptr) continue;
    const double w = target.weight;
    const int n = static_cast<int>(t->index.size());
    for (int k = 0; k < n; ++k) {
      double* row = v.row(t->index[k]).data();
      const float* delta = &t->delta[3 * static_cast<size_t>(k)];
      row[0] += w * delta[0];
      row[1] += w * delta[1];
      row[2] += w * delta[2];
    }
  }
  return v;
}

// Stature (m) of a subject: the vertical extent of its body.
absl::StatusOr<double> Stature(const Data& d, const MakeHumanSubject& subject) {
  SCAPE_ASSIGN_OR_RETURN(const Vertices v, MorphBase(d, subject));
  const auto up = v.topRows(d.num_body).col(1);
  return kMetresPerUnit * (up.maxCoeff() - up.minCoeff());
}

}  // namespace

absl::StatusOr<MakeHumanBody> MakeHumanGenerator::MakeBody(const Subject& subject) const {
  const Data& d = *data_;
  SCAPE_ASSIGN_OR_RETURN(const Vertices v, MorphBase(d, subject));

  // Bone heads from the joint groups, then the body frame: metres, +Z up, standing on z = 0 with
  // the pelvis joint above the origin.
  const Eigen::Matrix3d a = kMetresPerUnit * BodyFromMakeHuman();
  const int nb = static_cast<int>(d.bone_names.size());
  MakeHumanBody body;
  body.vertices = v.topRows(d.num_body) * a.transpose();
  body.bone_heads.resize(nb, 3);
  for (int b = 0; b < nb; ++b) {
    Eigen::RowVector3d sum = Eigen::RowVector3d::Zero();
    const std::vector<int>& group = d.joint_vertices[d.bone_head[b]];
    for (int i : group) sum += v.row(i);
    body.bone_heads.row(b) = (sum / static_cast<double>(group.size())) * a.transpose();
  }
  const Eigen::RowVector3d pelvis = body.bone_heads.row(d.driver[kPelvis]);
  const Eigen::RowVector3d shift(-pelvis.x(), -pelvis.y(), -body.vertices.col(2).minCoeff());
  body.vertices.rowwise() += shift;
  body.bone_heads.rowwise() += shift;
  body.joints.resize(kNumHumanParts, 3);
  for (int p = 0; p < kNumHumanParts; ++p) body.joints.row(p) = body.bone_heads.row(d.driver[p]);
  return body;
}

MakeHumanSubject MakeHumanGenerator::SampleSubject(std::mt19937_64& rng) const {
  Subject s;
  const bool male = Uniform01(rng) < 0.5;
  const double androgyny = 0.1 * Uniform01(rng);
  s.gender = male ? 1.0 - androgyny : androgyny;
  s.age = MakeHumanAgeValue(Uniform(rng, 18.0, 70.0));
  s.muscle = ClampedNormal(rng, 0.5, 0.15, 0.1, 0.9);
  s.weight = ClampedNormal(rng, 0.62, 0.18, 0.4, 1.0);
  // Stature from an adult population (solved for below): MakeHuman's height targets span about
  // 1.2 to 2.4 m, and its age blend makes young adults short.
  const double stature = male ? ClampedNormal(rng, 1.765, 0.07, 1.55, 2.00)
                              : ClampedNormal(rng, 1.635, 0.065, 1.45, 1.88);
  s.proportions = ClampedNormal(rng, 0.5, 0.2, 0.0, 1.0);
  // Ethnic mix: a flat Dirichlet.
  double e[3], sum = 0;
  for (double& x : e) sum += (x = -std::log(1.0 - Uniform01(rng)));
  s.african = e[0] / sum;
  s.asian = e[1] / sum;
  s.caucasian = e[2] / sum;
  s.breast_size = ClampedNormal(rng, 0.5, 0.15, 0.1, 0.9);
  s.breast_firmness = ClampedNormal(rng, 0.5, 0.15, 0.1, 0.9);
  // Measure modifiers independently; limb sizes shared by left and right with a small asymmetry.
  static const char* const kLimbKinds[] = {"-fat",         "-muscle",     "-scale-depth",
                                           "-scale-horiz", "-scale-vert", "hand-scale",
                                           "foot-scale",   "legs-height"};
  std::map<std::string, double> shared;
  const double fat = 2.0 * (s.weight - 0.5);       // in [−0.2, 1]
  for (const ModifierDef& m : data_->modifiers) {  // a fixed order: the modifier files'
    if (m.minus.empty()) continue;
    if (m.group == "measure") {
      // Girths follow the weight (MakeHuman's weight targets alone span only ~10 kg).
      const double girth = absl::StrContains(m.base, "-circ") ? 0.6 * fat : 0.0;
      s.modifiers[m.name] = ClampedNormal(rng, girth, 0.2, -0.8, 0.8);
    } else if (m.group == "armslegs") {
      bool limb = false;
      for (const char* kind : kLimbKinds) limb = limb || absl::StrContains(m.base, kind);
      if (!limb || absl::StrContains(m.base, "fingers")) continue;
      std::string key = m.name;
      if (absl::StartsWith(m.base, "l-") || absl::StartsWith(m.base, "r-")) {
        key = m.base.substr(2);
      }
      auto it = shared.find(key);
      if (it == shared.end()) {
        const double mean = absl::StrContains(m.base, "-fat") ? 0.5 * fat : 0.0;
        it = shared.emplace(key, mean + 0.2 * Normal(rng)).first;
      }
      s.modifiers[m.name] = std::clamp(it->second + 0.03 * Normal(rng), -0.7, 0.7);
    }
  }
  // The height value that gives the stature: the mesh is linear in it on [0, 0.5] and [0.5, 1].
  // On a data error the default stays; MakeBody reports the error.
  Subject probe = s;
  probe.height = 0.5;
  const absl::StatusOr<double> mid = Stature(*data_, probe);
  probe.height = stature >= (mid.ok() ? *mid : 0.0) ? 1.0 : 0.0;
  const absl::StatusOr<double> end = Stature(*data_, probe);
  s.height = 0.5;
  if (mid.ok() && end.ok() && std::abs(*end - *mid) > 1e-6) {
    s.height = std::clamp(0.5 + (probe.height - 0.5) * (stature - *mid) / (*end - *mid), 0.0, 1.0);
  }
  return s;
}

std::map<std::string, double> MakeHumanGenerator::Measure(const Body& body) const {
  if (body.vertices.rows() != data_->num_body) return {};
  const TriMesh mesh{body.vertices, data_->faces};
  const double volume = SignedVolume(mesh);
  return {{"height", body.vertices.col(2).maxCoeff() - body.vertices.col(2).minCoeff()},
          {"volume", volume},
          {"mass", volume * kBodyDensity}};
}

// Poses ----------------------------------------------------------------------------------------

absl::StatusOr<MakeHumanPose> MakeHumanGenerator::PoseFromParams(const BodyParams& params) const {
  const Data& d = *data_;
  SCAPE_RETURN_IF_ERROR(d.skeleton.CheckParams(params, static_cast<int>(params.betas.size())));
  MakeHumanPose pose;
  pose.name = "params";
  pose.bone_rotations.assign(d.bone_names.size(), Eigen::Matrix3d::Identity());
  pose.bone_rotations[d.root_bone] = AxisAngleToMatrix(params.global_orient);
  for (int j = 1; j < kNumHumanParts; ++j) {
    pose.bone_rotations[d.driver[j]] = d.skeleton.LocalRotation(j, params.body_pose);
  }
  // Shoulder rhythm: the clavicle takes kShoulderRhythm of the shoulder's rotation (same axis,
  // about its own head) and the upper arm the rest, so the arm keeps its orientation while the
  // shoulder rises and swings with it.
  for (int s = 0; s < 2; ++s) {
    Eigen::Matrix3d& arm = pose.bone_rotations[d.driver[s == 0 ? kLeftUpperArm : kRightUpperArm]];
    const Eigen::Matrix3d clavicle = AxisAngleToMatrix(kShoulderRhythm * MatrixToAxisAngle(arm));
    pose.bone_rotations[d.clavicle[s]] = clavicle;
    arm = clavicle.transpose() * arm;
  }
  pose.transl = params.transl;
  pose.params = params;
  return pose;
}

MakeHumanPose MakeHumanGenerator::SamplePose(std::mt19937_64& rng) const {
  BodyParams params;
  params.body_pose = SampleBodyPose(data_->skeleton, rng);
  MakeHumanPose pose = PoseFromParams(params).value();  // valid by construction
  pose.name = "sampled";
  return pose;
}

absl::StatusOr<Vertices> MakeHumanGenerator::PoseBody(const Body& body, const Pose& pose,
                                                      Vertices* joints) const {
  const Data& d = *data_;
  const int nb = static_cast<int>(d.bone_names.size());
  if (static_cast<int>(pose.bone_rotations.size()) != nb) {
    return absl::InvalidArgumentError(absl::StrCat("MakeHuman pose '", pose.name, "' has ",
                                                   pose.bone_rotations.size(),
                                                   " bone rotations; the skeleton has ", nb));
  }
  if (body.vertices.rows() != d.num_body || body.bone_heads.rows() != nb ||
      body.joints.rows() != kNumHumanParts) {
    return absl::InvalidArgumentError("MakeHuman body: sizes do not match the loaded data");
  }
  if (!pose.transl.allFinite()) {
    return absl::InvalidArgumentError(
        absl::StrCat("MakeHuman pose '", pose.name, "': transl is not finite"));
  }
  for (int b = 0; b < nb; ++b) {
    const Eigen::Matrix3d& r = pose.bone_rotations[b];
    if (!r.allFinite() || (r.transpose() * r - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
        r.determinant() < 0) {
      return absl::InvalidArgumentError(absl::StrCat("MakeHuman pose '", pose.name,
                                                     "': bone_rotations[", b, "] (",
                                                     d.bone_names[b], ") is not a rotation"));
    }
  }
  // Forward kinematics in world-aligned axes: each bone rotates about its head.
  std::vector<Eigen::Matrix3d> rot(nb);
  std::vector<Eigen::Vector3d> head(nb), trans(nb);
  for (int b = 0; b < nb; ++b) {
    const int p = d.bone_parent[b];
    const Eigen::Vector3d rest = body.bone_heads.row(b).transpose();
    if (p < 0) {
      rot[b] = pose.bone_rotations[b];
      head[b] = rest;
    } else {
      rot[b] = rot[p] * pose.bone_rotations[b];
      head[b] = head[p] + rot[p] * (rest - body.bone_heads.row(p).transpose());
    }
  }
  const Eigen::Vector3d shift =
      body.joints.row(kPelvis).transpose() + pose.transl - head[d.driver[kPelvis]];
  for (int b = 0; b < nb; ++b) {
    trans[b] = head[b] + shift - rot[b] * body.bone_heads.row(b).transpose();
  }
  if (joints != nullptr) {
    joints->resize(kNumHumanParts, 3);
    for (int p = 0; p < kNumHumanParts; ++p)
      joints->row(p) = (head[d.driver[p]] + shift).transpose();
  }
  Vertices out(d.num_body, 3);
  const SkinWeights& sw = d.weights;
  for (int v = 0; v < d.num_body; ++v) {
    const Eigen::Vector3d x = body.vertices.row(v).transpose();
    Eigen::Vector3d y = Eigen::Vector3d::Zero();
    for (int k = sw.offset[v]; k < sw.offset[v + 1]; ++k) {
      const int b = sw.bone[k];
      y += sw.weight[k] * (rot[b] * x + trans[b]);
    }
    out.row(v) = y.transpose();
  }
  return out;
}

// The database ---------------------------------------------------------------------------------

absl::StatusOr<Database> MakeMakeHumanDatabase(const MakeHumanOptions& options) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  const auto t0 = std::chrono::steady_clock::now();
  SCAPE_ASSIGN_OR_RETURN(const MakeHumanGenerator gen, MakeHumanGenerator::Load(options.data_dir));
  Database db = gen.Template();
  const MakeHumanBody& tmpl = gen.TemplateBody();
  const std::map<std::string, double> tmpl_measure = gen.Measure(tmpl);
  const int num_dofs = gen.TemplateSkeleton().NumPoseDofs();

  // Separate streams, so that the pose count does not change the subjects.
  std::mt19937_64 pose_rng(options.seed);
  std::mt19937_64 shape_rng(options.seed ^ 0x9e3779b97f4a7c15ULL);
  const std::vector<MakeHumanPose>& bvh = gen.BvhPoses();
  for (int i = 0; i < options.pose_count; ++i) {
    MakeHumanPose pose;
    if (i < static_cast<int>(bvh.size())) {
      pose = bvh[i];
    } else {
      pose = gen.SamplePose(pose_rng);
      pose.name = absl::StrFormat("sampled/%03d", i - static_cast<int>(bvh.size()));
    }
    DatabaseMesh mesh;
    mesh.file = absl::StrCat("pose/", absl::StrReplaceAll(pose.name, {{"/", "_"}}), ".ply");
    mesh.subject = "mh_template";
    mesh.pose = pose.name;
    mesh.set = DatabaseSet::kPose;
    SCAPE_ASSIGN_OR_RETURN(mesh.vertices, gen.PoseBody(tmpl, pose));
    // Stand the posed body on the floor (z = 0).
    const double floor = mesh.vertices.col(2).minCoeff();
    mesh.vertices.col(2).array() -= floor;
    if (pose.params.has_value()) pose.params->transl.z() -= floor;
    mesh.params = pose.params;
    mesh.measurements = tmpl_measure;
    db.meshes.push_back(std::move(mesh));
  }
  for (int i = 0; i < options.shape_subjects; ++i) {
    const MakeHumanSubject subject = gen.SampleSubject(shape_rng);
    SCAPE_ASSIGN_OR_RETURN(const MakeHumanBody body, gen.MakeBody(subject));
    DatabaseMesh mesh;
    mesh.subject = absl::StrFormat("mh_%03d", i);
    mesh.file = absl::StrCat("shape/", mesh.subject, ".ply");
    mesh.pose = "rest";
    mesh.set = DatabaseSet::kShape;
    mesh.vertices = body.vertices;
    BodyParams params;
    params.body_pose = Eigen::VectorXd::Zero(num_dofs);
    params.transl = (body.joints.row(kPelvis) - tmpl.joints.row(kPelvis)).transpose();
    mesh.params = params;
    mesh.measurements = gen.Measure(body);
    db.meshes.push_back(std::move(mesh));
  }
  CoreLog().info("makehuman: database of {} poses and {} subjects in {:.2f} s", options.pose_count,
               options.shape_subjects,
               std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  return db;
}

}  // namespace scape
