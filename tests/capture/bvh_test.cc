#include "core/capture/bvh.h"

#include <cmath>
#include <numbers>
#include <random>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/body/human_skeleton.h"
#include "core/body/rotation.h"
#include "core/util/file_io.h"
#include "tests/testing/test_util.h"

namespace scape {
namespace {

using ::testing::HasSubstr;
using Positions = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
constexpr double kPi = std::numbers::pi;

// A minimal BVH reader: the hierarchy's joints (file order) and the motion's values.
struct ParsedJoint {
  std::string name;
  int parent = -1;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  std::vector<std::string> channels;
  bool has_end_site = false;
};
struct ParsedBvh {
  std::vector<ParsedJoint> joints;
  int frames = 0;
  double frame_time = 0;
  std::vector<std::vector<double>> values;  // per frame, all channels in joint order
};

class BvhParser {
 public:
  explicit BvhParser(const std::string& text) : in_(text) {}

  bool Parse(ParsedBvh* out) {
    if (Next() != "HIERARCHY" || Next() != "ROOT") return false;
    if (!Node(-1, out)) return false;
    if (Next() != "MOTION" || Next() != "Frames:") return false;
    out->frames = std::stoi(Next());
    if (Next() != "Frame" || Next() != "Time:") return false;
    out->frame_time = std::stod(Next());
    size_t channels = 0;
    for (const ParsedJoint& j : out->joints) channels += j.channels.size();
    for (int f = 0; f < out->frames; ++f) {
      std::vector<double> v(channels);
      for (double& x : v) {
        const std::string t = Next();
        if (t.empty()) return false;
        x = std::stod(t);
      }
      out->values.push_back(std::move(v));
    }
    return Next().empty();  // nothing after the last frame
  }

 private:
  std::string Next() {
    std::string t;
    in_ >> t;
    return t;
  }
  bool Vector(Eigen::Vector3d* v) {
    for (int c = 0; c < 3; ++c) (*v)[c] = std::stod(Next());
    return true;
  }
  bool Node(int parent, ParsedBvh* out) {
    ParsedJoint j;
    j.name = Next();
    j.parent = parent;
    if (Next() != "{" || Next() != "OFFSET" || !Vector(&j.offset)) return false;
    if (Next() != "CHANNELS") return false;
    const int n = std::stoi(Next());
    for (int c = 0; c < n; ++c) j.channels.push_back(Next());
    const int index = static_cast<int>(out->joints.size());
    out->joints.push_back(j);
    for (;;) {
      const std::string t = Next();
      if (t == "}") return true;
      if (t == "JOINT") {
        if (!Node(index, out)) return false;
      } else if (t == "End") {
        Eigen::Vector3d end;
        if (Next() != "Site" || Next() != "{" || Next() != "OFFSET" || !Vector(&end) ||
            Next() != "}")
          return false;
        out->joints[index].has_end_site = true;
      } else {
        return false;
      }
    }
  }

  std::istringstream in_;
};

// Forward kinematics of a parsed file's frame: world positions of its joints (file order).
Positions ForwardKinematics(const ParsedBvh& bvh, int frame) {
  const int n = static_cast<int>(bvh.joints.size());
  Positions pos(n, 3);
  std::vector<Eigen::Matrix3d> world(n);
  size_t k = 0;
  for (int j = 0; j < n; ++j) {
    const ParsedJoint& jt = bvh.joints[j];
    Eigen::Vector3d translation = jt.offset;
    Eigen::Matrix3d local = Eigen::Matrix3d::Identity();
    for (const std::string& c : jt.channels) {
      const double v = bvh.values[frame][k++];
      const int axis = c[0] - 'X';
      if (c.substr(1) == "position") {
        translation[axis] += v;
      } else {
        local = local * AxisRotation(axis, v * kPi / 180);
      }
    }
    if (jt.parent < 0) {
      world[j] = local;
      pos.row(j) = translation.transpose();
    } else {
      world[j] = world[jt.parent] * local;
      pos.row(j) = pos.row(jt.parent) + (world[jt.parent] * translation).transpose();
    }
  }
  return pos;
}

// A subject of 1.62 m with slightly irregular joints, and the skeleton of 1.75 m.
Positions SubjectJoints(std::mt19937_64& rng) {
  const std::vector<Joint> joints = HumanJoints(1.62);
  std::normal_distribution<double> n(0.0, 0.005);
  Positions p(joints.size(), 3);
  for (size_t j = 0; j < joints.size(); ++j)
    p.row(j) = joints[j].rest_position.transpose() + Eigen::RowVector3d(n(rng), n(rng), n(rng));
  return p;
}

Skeleton SubjectSkeleton(const Positions& rest) {
  std::vector<Joint> joints = HumanJoints();
  for (size_t j = 0; j < joints.size(); ++j) joints[j].rest_position = rest.row(j).transpose();
  return *Skeleton::Create(joints);
}

// Random poses within the limits, then poses at the Euler decomposition's gimbal lock.
std::vector<BodyParams> TestFrames(const Skeleton& skeleton, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<BodyParams> frames;
  for (int f = 0; f < 8; ++f) {
    BodyParams p;
    p.transl = Eigen::Vector3d(u(rng), u(rng), 0.2 * u(rng));
    p.global_orient =
        Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized() * kPi * 0.95 * std::abs(u(rng));
    p.body_pose.resize(skeleton.NumPoseDofs());
    for (int j = 1; j < skeleton.NumJoints(); ++j) {
      for (size_t d = 0; d < skeleton.joint(j).dofs.size(); ++d) {
        const JointDof& dof = skeleton.joint(j).dofs[d];
        p.body_pose[skeleton.DofOffset(j) + d] =
            dof.min_angle + (dof.max_angle - dof.min_angle) * 0.5 * (1 + u(rng));
      }
    }
    p.betas = Eigen::VectorXd::Constant(3, 0.5);  // ignored
    frames.push_back(p);
  }
  // Rx(±90°) locally is the gimbal lock of Z·X·Y angles in the project's axes, Rx(−90°) (and the
  // hip's +90°) in the Y-up file's.
  for (double sign : {1.0, -1.0}) {
    BodyParams p = frames[0];
    p.global_orient = Eigen::Vector3d(sign * kPi / 2, 0, 0);
    p.body_pose.setZero();
    p.body_pose[skeleton.DofOffset(kLeftUpperArm)] = sign * kPi / 2;
    p.body_pose[skeleton.DofOffset(kRightUpperArm)] = -sign * kPi / 2;
    p.body_pose[skeleton.DofOffset(kLeftThigh)] = kPi / 2;
    frames.push_back(p);
  }
  return frames;
}

void ExpectMotionReproducesPose(BvhAxes axes, double units_per_metre) {
  std::mt19937_64 rng(7);
  const Skeleton skeleton = *Skeleton::Create(HumanJoints());
  const Positions rest = SubjectJoints(rng);
  const std::vector<BodyParams> frames = TestFrames(skeleton, rng);
  BvhOptions options;
  options.axes = axes;
  options.units_per_metre = units_per_metre;
  const auto text = BvhString(skeleton, rest, frames, 1.0 / 30, options);
  ASSERT_TRUE(text.ok()) << text.status();
  ParsedBvh bvh;
  ASSERT_TRUE(BvhParser(*text).Parse(&bvh)) << *text;
  ASSERT_EQ(bvh.joints.size(), static_cast<size_t>(kNumHumanParts));
  EXPECT_EQ(bvh.frames, static_cast<int>(frames.size()));
  EXPECT_NEAR(bvh.frame_time, 1.0 / 30, 1e-9);
  // The file's joints, by name, in the skeleton's indices; parents agree.
  std::vector<int> index(bvh.joints.size());
  int end_sites = 0;
  for (size_t i = 0; i < bvh.joints.size(); ++i) {
    index[i] = skeleton.FindJoint(bvh.joints[i].name);
    ASSERT_GE(index[i], 0) << bvh.joints[i].name;
    const int parent = bvh.joints[i].parent;
    EXPECT_EQ(parent < 0 ? -1 : index[parent], skeleton.joint(index[i]).parent);
    EXPECT_EQ(bvh.joints[i].channels.size(), parent < 0 ? 6u : 3u);
    EXPECT_EQ(bvh.joints[i].has_end_site, skeleton.Children(index[i]).empty());
    end_sites += bvh.joints[i].has_end_site;
  }
  EXPECT_EQ(end_sites, 5);  // head, hands, feet
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  if (axes == BvhAxes::kYUp) m << -1, 0, 0, 0, 0, 1, 0, 1, 0;
  const Skeleton subject = SubjectSkeleton(rest);
  for (size_t f = 0; f < frames.size(); ++f) {
    const Positions expected = subject.Pose(frames[f]).joint_positions;
    const Positions got = ForwardKinematics(bvh, static_cast<int>(f));
    for (size_t i = 0; i < bvh.joints.size(); ++i) {
      const Eigen::Vector3d file_m = got.row(i).transpose() / units_per_metre;
      const Eigen::Vector3d want = m * expected.row(index[i]).transpose();
      EXPECT_LT((file_m - want).norm(), 1e-6)
          << "frame " << f << " joint " << bvh.joints[i].name << ": " << file_m.transpose()
          << " vs " << want.transpose();
    }
  }
}

TEST(Bvh, ForwardKinematicsOfTheFileReproducesThePoseYUpCentimetres) {
  ExpectMotionReproducesPose(BvhAxes::kYUp, 100.0);
}

TEST(Bvh, ForwardKinematicsOfTheFileReproducesThePoseZUpMetres) {
  ExpectMotionReproducesPose(BvhAxes::kZUp, 1.0);
}

TEST(Bvh, HeaderNamesTheChannelsAndTheRestBones) {
  std::mt19937_64 rng(3);
  const Skeleton skeleton = *Skeleton::Create(HumanJoints());
  const Positions rest = SubjectJoints(rng);
  BvhOptions options;
  options.axes = BvhAxes::kZUp;
  const auto text = BvhString(skeleton, rest, {}, 0.04, options);
  ASSERT_TRUE(text.ok()) << text.status();
  EXPECT_THAT(*text, HasSubstr("ROOT pelvis\n{\n\tOFFSET 0.000000 0.000000 0.000000\n\tCHANNELS 6 "
                               "Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"));
  EXPECT_THAT(*text, HasSubstr("\tJOINT chest\n\t{\n"));
  EXPECT_THAT(*text, HasSubstr("MOTION\nFrames: 0\nFrame Time: 0.04\n"));
  ParsedBvh bvh;
  ASSERT_TRUE(BvhParser(*text).Parse(&bvh));
  for (size_t i = 1; i < bvh.joints.size(); ++i) {
    const int j = skeleton.FindJoint(bvh.joints[i].name);
    const Eigen::Vector3d bone = (rest.row(j) - rest.row(skeleton.joint(j).parent)).transpose();
    EXPECT_LT((bvh.joints[i].offset - 100 * bone).norm(), 1e-5) << bvh.joints[i].name;  // cm
  }
}

TEST(Bvh, EulerAnglesReproduceTheRotationAndStayContinuous) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const auto compose = [](const Eigen::Vector3d& e) {
    return Eigen::Matrix3d(AxisRotation(2, e[0]) * AxisRotation(0, e[1]) * AxisRotation(1, e[2]));
  };
  for (int i = 0; i < 200; ++i) {
    const Eigen::Matrix3d r =
        AxisAngleToMatrix(Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized() * kPi * u(rng));
    const Eigen::Vector3d e = RotationToEulerZxy(r, Eigen::Vector3d::Zero());
    EXPECT_LT((compose(e) - r).norm(), 1e-12) << i;
    EXPECT_LE(e.cwiseAbs().maxCoeff(), kPi + 1e-12);  // unwrapped towards the zero hint
  }
  // Gimbal lock: b = ±90°; a keeps the remaining freedom, c keeps the hint's value.
  for (double b : {kPi / 2, -kPi / 2}) {
    const Eigen::Vector3d truth(0.4, b, -0.7);
    const Eigen::Vector3d e = RotationToEulerZxy(compose(truth), Eigen::Vector3d(0.3, b, -0.7));
    EXPECT_LT((compose(e) - compose(truth)).norm(), 1e-12);
    EXPECT_NEAR(e[2], -0.7, 1e-12);
    EXPECT_NEAR(e[0], 0.4, 1e-9);
  }
  // Unwrapping: the same rotation near a previous frame's angles beyond ±180°.
  const Eigen::Vector3d far(3.0 + 2 * kPi, 0.2, -3.0 - 2 * kPi);
  const Eigen::Vector3d e = RotationToEulerZxy(compose(far), far + Eigen::Vector3d::Constant(0.01));
  EXPECT_LT((e - far).norm(), 1e-9);
  // The other branch (a + π, π − b, c + π) when it is nearer the previous frame.
  const Eigen::Vector3d flipped(0.1 + kPi, kPi - 0.3, 0.2 + kPi);
  const Eigen::Vector3d f = RotationToEulerZxy(compose(flipped), flipped);
  EXPECT_LT((f - flipped).norm(), 1e-9);
}

TEST(Bvh, TwoTurnsOfTheRootUnwrapToSevenHundredTwentyDegrees) {
  const Skeleton skeleton = *Skeleton::Create(HumanJoints());
  std::vector<Joint> joints = HumanJoints();
  Positions rest(joints.size(), 3);
  for (size_t j = 0; j < joints.size(); ++j) rest.row(j) = joints[j].rest_position.transpose();
  std::vector<BodyParams> frames;
  for (int f = 0; f <= 144; ++f) {
    BodyParams p;
    p.body_pose = Eigen::VectorXd::Zero(skeleton.NumPoseDofs());
    const Eigen::Matrix3d r = AxisRotation(2, f * 5.0 * kPi / 180);
    p.global_orient = MatrixToAxisAngle(r);
    frames.push_back(p);
  }
  BvhOptions options;
  options.axes = BvhAxes::kZUp;
  const auto text = BvhString(skeleton, rest, frames, 0.01, options);
  ASSERT_TRUE(text.ok()) << text.status();
  ParsedBvh bvh;
  ASSERT_TRUE(BvhParser(*text).Parse(&bvh));
  ASSERT_EQ(bvh.values.size(), frames.size());
  for (size_t f = 0; f < frames.size(); ++f) {
    EXPECT_NEAR(bvh.values[f][3], 5.0 * f, 1e-6) << "frame " << f;  // Zrotation of the root
    EXPECT_NEAR(bvh.values[f][4], 0.0, 1e-6);
    EXPECT_NEAR(bvh.values[f][5], 0.0, 1e-6);
  }
}

TEST(Bvh, WritesTheFileAndNamesWhatIsWrong) {
  testing::TempDir dir;
  const Skeleton skeleton = *Skeleton::Create(HumanJoints());
  std::mt19937_64 rng(5);
  const Positions rest = SubjectJoints(rng);
  std::vector<BodyParams> frames = TestFrames(skeleton, rng);
  const std::string path = dir.File("motion.bvh");
  ASSERT_TRUE(WriteBvh(path, skeleton, rest, frames, 0.02).ok());
  EXPECT_EQ(ReadFileBytes(path).value(), BvhString(skeleton, rest, frames, 0.02).value());

  const auto error = [&](const std::vector<BodyParams>& f, const Positions& r, double dt,
                         const BvhOptions& o = {}) {
    const absl::Status s = BvhString(skeleton, r, f, dt, o).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
    return std::string(s.message());
  };
  std::vector<BodyParams> bad = frames;
  bad[1].body_pose.conservativeResize(31);
  EXPECT_THAT(error(bad, rest, 0.02), HasSubstr("frames[1]: body_pose has 31 values"));
  bad = frames;
  bad[2].transl.y() = NAN;
  EXPECT_THAT(error(bad, rest, 0.02), HasSubstr("frames[2]: transl is not finite"));
  bad = frames;
  bad[0].body_pose[skeleton.DofOffset(kHead)] = INFINITY;
  EXPECT_THAT(error(bad, rest, 0.02), HasSubstr("frames[0]: body_pose[3] (head.x) is not finite"));
  bad = frames;
  bad[3].global_orient.x() = NAN;
  EXPECT_THAT(error(bad, rest, 0.02), HasSubstr("frames[3]: global_orient"));
  EXPECT_THAT(error(frames, rest.topRows(4), 0.02), HasSubstr("rest_joints has 4 rows"));
  Positions nan_rest = rest;
  nan_rest(kLeftFoot, 2) = NAN;
  EXPECT_THAT(error(frames, nan_rest, 0.02), HasSubstr("rest_joints row 11 ('l_foot')"));
  EXPECT_THAT(error(frames, rest, 0.0), HasSubstr("frame_time_s"));
  EXPECT_THAT(error(frames, rest, NAN), HasSubstr("frame_time_s"));
  BvhOptions o;
  o.units_per_metre = -1;
  EXPECT_THAT(error(frames, rest, 0.02, o), HasSubstr("units_per_metre"));
  // Errors of the file name it; a missing folder is not created.
  const std::string missing = dir.File("no/such/folder/motion.bvh");
  const absl::Status s = WriteBvh(missing, skeleton, rest, frames, 0.02);
  EXPECT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr(missing));
  bad = frames;
  bad[1].body_pose.conservativeResize(2);
  EXPECT_THAT(WriteBvh(path, skeleton, rest, bad, 0.02).message(),
              HasSubstr(path + ": BVH: frames[1]"));
}

}  // namespace
}  // namespace scape
