#include "core/body/bvh.h"

#include <cmath>
#include <numbers>
#include <random>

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

// Forward kinematics of a parsed file's frame: world positions of its joints (file order).
Positions ForwardKinematics(const BvhMotion& bvh, int frame) {
  const int n = static_cast<int>(bvh.joints.size());
  Positions pos(n, 3);
  std::vector<Eigen::Matrix3d> world(n);
  for (int j = 0; j < n; ++j) {
    const int parent = bvh.joints[j].parent;
    const Eigen::Matrix3d local = bvh.LocalRotation(frame, j);
    const Eigen::Vector3d translation = bvh.LocalTranslation(frame, j);
    if (parent < 0) {
      world[j] = local;
      pos.row(j) = translation.transpose();
    } else {
      world[j] = world[parent] * local;
      pos.row(j) = pos.row(parent) + (world[parent] * translation).transpose();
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
  const absl::StatusOr<BvhMotion> parsed = ParseBvh(*text, "motion.bvh");
  ASSERT_TRUE(parsed.ok()) << parsed.status() << "\n" << *text;
  const BvhMotion& bvh = *parsed;
  ASSERT_EQ(bvh.joints.size(), static_cast<size_t>(kNumHumanParts));
  EXPECT_EQ(bvh.num_frames, static_cast<int>(frames.size()));
  EXPECT_NEAR(bvh.frame_time_s, 1.0 / 30, 1e-9);
  // The file's joints, by name, in the skeleton's indices; parents agree.
  std::vector<int> index(bvh.joints.size());
  int end_sites = 0;
  for (size_t i = 0; i < bvh.joints.size(); ++i) {
    index[i] = skeleton.FindJoint(bvh.joints[i].name);
    ASSERT_GE(index[i], 0) << bvh.joints[i].name;
    const int parent = bvh.joints[i].parent;
    EXPECT_EQ(parent < 0 ? -1 : index[parent], skeleton.joint(index[i]).parent);
    EXPECT_EQ(bvh.joints[i].channels.size(), parent < 0 ? 6u : 3u);
    EXPECT_EQ(bvh.joints[i].end_site.has_value(), skeleton.Children(index[i]).empty());
    end_sites += bvh.joints[i].end_site.has_value();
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
  const BvhMotion bvh = ParseBvh(*text, "motion.bvh").value();
  EXPECT_EQ(bvh.num_frames, 0);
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
  const BvhMotion bvh = ParseBvh(*text, "motion.bvh").value();
  ASSERT_EQ(bvh.num_frames, static_cast<int>(frames.size()));
  ASSERT_EQ(bvh.joints[0].channels[3], BvhChannel::kZrotation);
  for (int f = 0; f < bvh.num_frames; ++f) {
    EXPECT_NEAR(bvh.Value(f, 3), 5.0 * f, 1e-6) << "frame " << f;  // Zrotation of the root
    EXPECT_NEAR(bvh.Value(f, 4), 0.0, 1e-6);
    EXPECT_NEAR(bvh.Value(f, 5), 0.0, 1e-6);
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

TEST(Bvh, ReaderTakesAnyChannelOrderAndPositionsOnAnyJoint) {
  const std::string text =
      "HIERARCHY\nROOT hips\n{\n  OFFSET 1 2 3\n  CHANNELS 3 Zposition Xrotation Yposition\n"
      "  JOINT knee\n  {\n    OFFSET 0 -4 0\n    CHANNELS 4 Yrotation Xposition Zrotation "
      "Xrotation\n    End Site\n    {\n      OFFSET 0 -2 0\n    }\n  }\n}\n"
      "MOTION\nFrames: 2\nFrame Time: 0.5\n"
      "0.5 90 -1  10 0.25 20 30\n"
      "0 0 0  0 0 0 0\n";
  const absl::StatusOr<BvhMotion> bvh = ParseBvh(text, "two.bvh");
  ASSERT_TRUE(bvh.ok()) << bvh.status();
  ASSERT_EQ(bvh->joints.size(), 2u);
  EXPECT_EQ(bvh->num_channels, 7);
  EXPECT_EQ(bvh->joints[1].first_channel, 3);
  EXPECT_EQ(bvh->joints[1].parent, 0);
  EXPECT_EQ(bvh->frame_time_s, 0.5);
  EXPECT_FALSE(bvh->joints[0].end_site.has_value());
  ASSERT_TRUE(bvh->joints[1].end_site.has_value());
  EXPECT_EQ(*bvh->joints[1].end_site, Eigen::Vector3d(0, -2, 0));
  EXPECT_EQ(bvh->LocalTranslation(0, 0), Eigen::Vector3d(1, 1, 3.5));
  EXPECT_EQ(bvh->LocalTranslation(1, 0), Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(bvh->LocalTranslation(0, 1), Eigen::Vector3d(0.25, -4, 0));
  EXPECT_TRUE(bvh->LocalRotation(0, 0).isApprox(AxisRotation(0, kPi / 2), 1e-15));
  const Eigen::Matrix3d knee = AxisRotation(1, 10 * kPi / 180) * AxisRotation(2, 20 * kPi / 180) *
                               AxisRotation(0, 30 * kPi / 180);
  EXPECT_TRUE(bvh->LocalRotation(0, 1).isApprox(knee, 1e-15));
  EXPECT_TRUE(bvh->LocalRotation(1, 1).isIdentity());
  EXPECT_STREQ(BvhChannelName(bvh->joints[1].channels[1]), "Xposition");
}

TEST(Bvh, ReaderNamesTheFileAndTheLineOfWhatIsWrong) {
  const auto error = [](const std::string& text) {
    const absl::Status s = ParseBvh(text, "bad.bvh").status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
    return std::string(s.message());
  };
  const std::string head = "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\n";
  EXPECT_THAT(error("ROOT a"), HasSubstr("bad.bvh: line 1: expected 'HIERARCHY'"));
  EXPECT_THAT(error("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Wrotation\n}"),
              HasSubstr("bad.bvh: line 5: unknown channel 'Wrotation'"));
  EXPECT_THAT(error(head + "MOTION\nFrames: 1\nFrame Time: 0.1\n"),
              HasSubstr("unexpected end of file, expected a number"));
  EXPECT_THAT(error(head + "MOTION\nFrames: 1\nFrame Time: 0.1\n5 6\n"),
              HasSubstr("line 10: unexpected values after the last frame"));
  EXPECT_THAT(error(head + "MOTION\nFrames: -2\nFrame Time: 0.1\n"),
              HasSubstr("the frame count must be a non-negative integer"));
  EXPECT_THAT(error(head + "MOTION\nFrames: 1\nFrame Time: 0.1\nnan\n"),
              HasSubstr("expected a number, found 'nan'"));
  const absl::Status missing = ReadBvh("/no/such/motion.bvh").status();
  EXPECT_FALSE(missing.ok());
  EXPECT_THAT(missing.message(), HasSubstr("/no/such/motion.bvh"));
}

TEST(Bvh, ReadingAWrittenFileGivesBackItsRotations) {
  testing::TempDir dir;
  const Skeleton skeleton = *Skeleton::Create(HumanJoints());
  std::mt19937_64 rng(9);
  const Positions rest = SubjectJoints(rng);
  const std::vector<BodyParams> frames = TestFrames(skeleton, rng);
  const std::string path = dir.File("motion.bvh");
  BvhOptions options;
  options.axes = BvhAxes::kZUp;
  ASSERT_TRUE(WriteBvh(path, skeleton, rest, frames, 0.02, options).ok());
  const absl::StatusOr<BvhMotion> bvh = ReadBvh(path);
  ASSERT_TRUE(bvh.ok()) << bvh.status();
  for (size_t f = 0; f < frames.size(); ++f) {
    const SkeletonPose pose = SubjectSkeleton(rest).Pose(frames[f]);
    for (size_t i = 0; i < bvh->joints.size(); ++i) {
      const int j = skeleton.FindJoint(bvh->joints[i].name);
      EXPECT_LT(
          (bvh->LocalRotation(static_cast<int>(f), static_cast<int>(i)) - pose.local_rotations[j])
              .norm(),
          1e-7)
          << "frame " << f << " joint " << bvh->joints[i].name;
    }
  }
}

}  // namespace
}  // namespace scape
