#include "core/body/skeleton.h"

#include <numbers>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "core/body/human_skeleton.h"
#include "core/body/rotation.h"
#include "tests/testing/test_util.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

Skeleton Human() { return Skeleton::Create(HumanJoints(1.75)).value(); }

TEST(Skeleton, HumanTreeHasFifteenPartsAndThirtyTwoDofs) {
  const Skeleton s = Human();
  EXPECT_EQ(s.NumJoints(), 15);
  EXPECT_EQ(s.NumPoseDofs(), 32);
  EXPECT_EQ(s.FindJoint("l_shin"), kLeftShin);
  EXPECT_EQ(s.joint(kLeftShin).parent, kLeftThigh);
  EXPECT_THAT(s.AdjacentJoints(kChest),
              ::testing::ElementsAre(kChest, kHead, kLeftUpperArm, kRightUpperArm));
  EXPECT_THAT(s.AdjacentJoints(kPelvis), ::testing::ElementsAre(kChest, kLeftThigh, kRightThigh));
  EXPECT_EQ(s.DofName(s.DofOffset(kLeftShin)), "l_shin.x");
}

TEST(Skeleton, ZeroPoseReproducesRestJoints) {
  const Skeleton s = Human();
  BodyParams p;
  p.body_pose = Eigen::VectorXd::Zero(s.NumPoseDofs());
  const SkeletonPose pose = s.Pose(p);
  for (int j = 0; j < s.NumJoints(); ++j) {
    EXPECT_NEAR((pose.joint_positions.row(j).transpose() - s.joint(j).rest_position).norm(), 0.0,
                1e-15);
    EXPECT_TRUE(pose.world_rotations[j].isIdentity(1e-15));
  }
}

TEST(Skeleton, KneeFlexionMovesTheAnkleBackwardAndKeepsBoneLength) {
  const Skeleton s = Human();
  BodyParams p;
  p.body_pose = Eigen::VectorXd::Zero(s.NumPoseDofs());
  const double angle = -std::numbers::pi / 2;  // within [-150°, 0]
  p.body_pose[s.DofOffset(kLeftShin)] = angle;
  const SkeletonPose pose = s.Pose(p);
  const Eigen::Vector3d knee = pose.joint_positions.row(kLeftShin);
  const Eigen::Vector3d ankle = pose.joint_positions.row(kLeftFoot);
  const Eigen::Vector3d rest_bone =
      s.joint(kLeftFoot).rest_position - s.joint(kLeftShin).rest_position;
  EXPECT_NEAR((ankle - knee).norm(), rest_bone.norm(), 1e-12);
  EXPECT_LT(ankle.y(), knee.y() - 0.9 * rest_bone.norm());  // the foot swings back (−Y)
  EXPECT_NEAR(ankle.z(), knee.z(), 0.02);
  // The right leg and everything upstream stay put.
  EXPECT_NEAR(
      (pose.joint_positions.row(kRightFoot).transpose() - s.joint(kRightFoot).rest_position).norm(),
      0, 1e-15);
  EXPECT_NEAR(
      (pose.joint_positions.row(kLeftShin).transpose() - s.joint(kLeftShin).rest_position).norm(),
      0, 1e-15);
}

TEST(Skeleton, GlobalOrientRotatesAboutTheRootAndTranslMovesIt) {
  const Skeleton s = Human();
  BodyParams p;
  p.body_pose = Eigen::VectorXd::Zero(s.NumPoseDofs());
  p.global_orient = Eigen::Vector3d(0, 0, std::numbers::pi / 2);
  p.transl = Eigen::Vector3d(1, 2, 3);
  const SkeletonPose pose = s.Pose(p);
  const Eigen::Vector3d root = s.joint(0).rest_position;
  EXPECT_NEAR((pose.joint_positions.row(0).transpose() - (root + p.transl)).norm(), 0, 1e-12);
  const Eigen::Vector3d hand = s.joint(kRightHand).rest_position - root;  // along +X
  const Eigen::Vector3d expect = AxisAngleToMatrix(p.global_orient) * hand + root + p.transl;
  EXPECT_NEAR((pose.joint_positions.row(kRightHand).transpose() - expect).norm(), 0, 1e-12);
}

TEST(Skeleton, RotationHelpersRoundTrip) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> n;
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d aa =
        Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized() * (0.01 + 3.0 * i / 100.0);
    const Eigen::Matrix3d r = AxisAngleToMatrix(aa);
    EXPECT_NEAR((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
    EXPECT_NEAR((MatrixToAxisAngle(r) - aa).norm(), 0, 1e-9);
  }
  EXPECT_NEAR(
      (AxisAngleToMatrix(Eigen::Vector3d(1e-14, 0, 0)) - Eigen::Matrix3d::Identity()).norm(), 0,
      1e-13);
}

TEST(Skeleton, JointFrameTurnsTheDofAxes) {
  std::vector<Joint> joints(2);
  joints[0].name = "root";
  joints[1] = {"arm", 0, {1, 0, 0}, Eigen::Matrix3d::Identity(), {{0, -3, 3}}};
  // Frame whose x axis is the body's y axis.
  joints[1].frame = AxisRotation(2, std::numbers::pi / 2);
  const Skeleton s = Skeleton::Create(joints).value();
  Eigen::VectorXd pose(1);
  pose << 0.4;
  EXPECT_NEAR((s.LocalRotation(1, pose) - AxisRotation(1, 0.4)).norm(), 0, 1e-12);
}

TEST(Skeleton, AnglesForInvertsLocalRotationWhateverTheFrame) {
  const Skeleton apose = Skeleton::Create(testing::APoseHumanJoints()).value();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.2, 1.2);
  for (const int j : {kLeftUpperArm, kRightForearm, kChest, kLeftShin}) {
    for (int trial = 0; trial < 20; ++trial) {
      Eigen::VectorXd pose = Eigen::VectorXd::Zero(apose.NumPoseDofs());
      const int n = static_cast<int>(apose.joint(j).dofs.size());
      for (int k = 0; k < n; ++k) pose[apose.DofOffset(j) + k] = u(rng);
      const Eigen::VectorXd angles = apose.AnglesFor(j, apose.LocalRotation(j, pose));
      ASSERT_EQ(angles.size(), n);
      EXPECT_NEAR((angles - pose.segment(apose.DofOffset(j), n)).norm(), 0, 1e-9)
          << apose.joint(j).name << " trial " << trial;
    }
  }
  // A rotation in body axes becomes angles about the joint's own turned axes: about the body's
  // forward axis, the A-pose shoulder's y DOF (its frame turns about y) does it alone.
  const Eigen::VectorXd y = apose.AnglesFor(kLeftUpperArm, AxisRotation(1, 0.3));
  EXPECT_NEAR((y - Eigen::Vector3d(0, 0.3, 0)).norm(), 0, 1e-9);
  // About the body's lateral axis it takes the x and z DOFs together.
  const Eigen::VectorXd x = apose.AnglesFor(kLeftUpperArm, AxisRotation(0, 0.3));
  EXPECT_GT(std::abs(x[0]), 0.1);
  EXPECT_GT(std::abs(x[2]), 0.1);
  Eigen::VectorXd pose = Eigen::VectorXd::Zero(apose.NumPoseDofs());
  pose.segment<3>(apose.DofOffset(kLeftUpperArm)) = x;
  EXPECT_NEAR((apose.LocalRotation(kLeftUpperArm, pose) - AxisRotation(0, 0.3)).norm(), 0, 1e-9);
}

TEST(Skeleton, DofJacobianIsTheDerivativeByTheJointsAngles) {
  const Skeleton s = Human();
  Eigen::VectorXd pose = Eigen::VectorXd::Zero(s.NumPoseDofs());
  pose[s.DofOffset(kLeftShin)] = -0.7;
  const Eigen::Vector3d v(0.1, 0.2, -0.4);
  const auto f = [&](const Eigen::VectorXd& p) -> Eigen::VectorXd {
    return s.LocalRotation(kLeftShin, p) * v;
  };
  // The knee turns about x: d/dθ (Rx(θ)·v) = Rx(θ)·(x × v).
  const Eigen::MatrixXd jac = s.DofJacobian(kLeftShin, pose, f);
  ASSERT_EQ(jac.rows(), 3);
  ASSERT_EQ(jac.cols(), 1);
  EXPECT_NEAR(
      (jac.col(0) - AxisRotation(0, -0.7) * Eigen::Vector3d(Eigen::Vector3d::UnitX()).cross(v))
          .norm(),
      0, 1e-8);
  EXPECT_EQ(s.DofJacobian(kPelvis, pose, f).cols(), 0);  // the root has no DOFs
}

TEST(Skeleton, HangingArmAnglesHangTheArmWhateverTheRestPose) {
  constexpr double kDeg = std::numbers::pi / 180;
  // The T-pose: the y DOF lowers, the x DOF swings.
  const Skeleton t = Human();
  EXPECT_NEAR(
      (HangingArmAngles(t, kLeftUpperArm, 70 * kDeg, 0.3) - Eigen::Vector3d(0.3, -70 * kDeg, 0))
          .norm(),
      0, 1e-9);
  EXPECT_NEAR(
      (HangingArmAngles(t, kRightUpperArm, 70 * kDeg, 0.3) - Eigen::Vector3d(0.3, 70 * kDeg, 0))
          .norm(),
      0, 1e-9);
  // The A-pose: the arms are 48° down already, and the elbow ends where the T-pose's does.
  const Skeleton a = Skeleton::Create(testing::APoseHumanJoints()).value();
  for (const double swing : {0.0, 0.4, -0.4}) {
    for (const Skeleton* s : {&t, &a}) {
      BodyParams p;
      p.body_pose = Eigen::VectorXd::Zero(s->NumPoseDofs());
      for (const int j : {kLeftUpperArm, kRightUpperArm})
        p.body_pose.segment<3>(s->DofOffset(j)) = HangingArmAngles(*s, j, 70 * kDeg, swing);
      const SkeletonPose posed = s->Pose(p);
      for (const int j : {kLeftUpperArm, kRightUpperArm}) {
        const double side = j == kLeftUpperArm ? -1.0 : 1.0;
        const Eigen::Vector3d bone =
            (posed.joint_positions.row(j + 1) - posed.joint_positions.row(j)).transpose();
        const Eigen::Vector3d want =
            AxisRotation(0, swing) *
            Eigen::Vector3d(side * std::cos(70 * kDeg), 0, -std::sin(70 * kDeg));
        EXPECT_NEAR((bone.normalized() - want).norm(), 0, 1e-9)
            << (s == &a ? "A-pose " : "T-pose ") << s->joint(j).name << " swing " << swing;
      }
    }
  }
  EXPECT_NEAR(std::abs(HangingArmAngles(a, kLeftUpperArm, 70 * kDeg, 0)[1]), 22 * kDeg, 1e-9);
  EXPECT_EQ(HangingArmAngles(t, kLeftHand, 70 * kDeg, 0).size(), 0);  // no child
}

TEST(Skeleton, LimitsClamp) {
  const Skeleton s = Human();
  Eigen::VectorXd pose = Eigen::VectorXd::Constant(s.NumPoseDofs(), 10.0);
  s.ClampToLimits(&pose);
  EXPECT_DOUBLE_EQ(pose[s.DofOffset(kLeftShin)], 0.0);
  EXPECT_DOUBLE_EQ(pose[s.DofOffset(kLeftThigh)], s.joint(kLeftThigh).dofs[0].max_angle);
}

TEST(Skeleton, CheckParamsNamesTheBadField) {
  const Skeleton s = Human();
  BodyParams p;
  p.body_pose = Eigen::VectorXd::Zero(31);
  EXPECT_THAT(std::string(s.CheckParams(p, 10).message()), HasSubstr("body_pose has 31 values"));
  p.body_pose = Eigen::VectorXd::Zero(32);
  p.body_pose[s.DofOffset(kLeftShin)] = std::nan("");
  EXPECT_THAT(std::string(s.CheckParams(p, 10).message()), HasSubstr("(l_shin.x) is not finite"));
  p.body_pose.setZero();
  p.betas = Eigen::VectorXd::Zero(11);
  EXPECT_THAT(std::string(s.CheckParams(p, 10).message()), HasSubstr("betas has 11 values"));
  p.betas = Eigen::VectorXd::Zero(3);
  p.transl.x() = INFINITY;
  EXPECT_THAT(std::string(s.CheckParams(p, 10).message()), HasSubstr("transl is not finite"));
}

TEST(Skeleton, CreateRejectsBadTrees) {
  auto expect_error = [](std::vector<Joint> j, const std::string& what) {
    auto s = Skeleton::Create(std::move(j));
    ASSERT_FALSE(s.ok()) << "expected: " << what;
    EXPECT_THAT(std::string(s.status().message()), HasSubstr(what));
  };
  std::vector<Joint> base = HumanJoints();
  expect_error({}, "no joints");
  {
    auto j = base;
    j[3].name = "chest";
    expect_error(j, "duplicate name");
  }
  {
    auto j = base;
    j[4].parent = 40;
    expect_error(j, "parent index 40 out of range");
  }
  {
    auto j = base;
    j[1].parent = 2;  // chest <-> head
    expect_error(j, "cycle");
  }
  {
    auto j = base;
    j[kLeftThigh].parent = kRightFoot;  // listed before its parent, no cycle
    expect_error(j, "listed before its parent");
  }
  {
    auto j = base;
    j[5].parent = -1;
    expect_error(j, "only the first joint may be a root");
  }
  {
    auto j = base;
    j[2].dofs[0].axis = 3;
    expect_error(j, "axis 3");
  }
  {
    auto j = base;
    j[2].dofs[1].min_angle = 1;
    j[2].dofs[1].max_angle = 0;
    expect_error(j, "limits");
  }
  {
    auto j = base;
    j[2].frame(0, 0) = 2;
    expect_error(j, "frame is not a rotation");
  }
  {
    auto j = base;
    j[7].rest_position.x() = std::nan("");
    expect_error(j, "rest_position is not finite");
  }
}

}  // namespace
}  // namespace scape
