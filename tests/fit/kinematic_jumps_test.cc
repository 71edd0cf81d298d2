#include "core/fit/kinematic_jumps.h"

#include <random>

#include <gtest/gtest.h>

#include "core/body/human_skeleton.h"
#include "core/body/rotation.h"

namespace scape {
namespace {

class KinematicJumpsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    skel_ = Skeleton::Create(HumanJoints()).value();
    anatomy_ = HumanAnatomy(skel_);
    symmetry_ = FindLimbSymmetry(skel_, anatomy_, Eigen::Vector3d::UnitZ());
  }

  int Dof(const std::string& joint, int k) const {
    return skel_.DofOffset(skel_.FindJoint(joint)) + k;
  }

  // A random pose inside the limits with the spine and head straight (a left–right symmetric
  // torso), seeded.
  Eigen::VectorXd RandomLimbPose(uint32_t seed) const {
    std::mt19937 rng(seed);
    Eigen::VectorXd pose(skel_.NumPoseDofs());
    for (int j = 1; j < skel_.NumJoints(); ++j) {
      const Joint& joint = skel_.joint(j);
      for (size_t k = 0; k < joint.dofs.size(); ++k) {
        std::uniform_real_distribution<double> u(joint.dofs[k].min_angle, joint.dofs[k].max_angle);
        pose[skel_.DofOffset(j) + k] = anatomy_.sides[j] != BodySide::kMidline ? u(rng) : 0.0;
      }
    }
    return pose;
  }

  Eigen::Vector3d Position(const BodyParams& p, const std::string& joint) const {
    return skel_.Pose(p).joint_positions.row(skel_.FindJoint(joint)).transpose();
  }

  Skeleton skel_;
  SkeletonAnatomy anatomy_;
  LimbSymmetry symmetry_;
};

TEST_F(KinematicJumpsTest, FindsTheLimbChainsAndTheirMirrorImages) {
  ASSERT_EQ(symmetry_.chains.size(), 4u);
  std::vector<std::string> roots;
  for (const auto& chain : symmetry_.chains) {
    ASSERT_EQ(chain.size(), 3u);
    roots.push_back(skel_.joint(chain[0]).name);
  }
  EXPECT_EQ(roots, (std::vector<std::string>{"l_upper_arm", "r_upper_arm", "l_thigh", "r_thigh"}));
  ASSERT_EQ(symmetry_.mirror_pairs.size(), 2u);
  EXPECT_EQ(symmetry_.mirror_pairs[0], std::make_pair(0, 1));
  EXPECT_EQ(symmetry_.mirror_pairs[1], std::make_pair(2, 3));
  // An involution on the limbs' DOFs; the spine and head have none.
  for (int d = 0; d < skel_.NumPoseDofs(); ++d) {
    const int m = symmetry_.mirror_dof[d];
    if (m < 0) {
      EXPECT_EQ(symmetry_.mirror_sign[d], 0.0) << skel_.DofName(d);
      continue;
    }
    EXPECT_EQ(symmetry_.mirror_dof[m], d) << skel_.DofName(d);
    EXPECT_EQ(symmetry_.mirror_sign[m], symmetry_.mirror_sign[d]) << skel_.DofName(d);
  }
  EXPECT_EQ(symmetry_.mirror_dof[Dof("chest", 2)], -1);
  // Angles about the lateral axis (flexion of the hip and knee) keep their sign; the others
  // (abduction, rotation, the elbow's flexion about z) change it.
  EXPECT_EQ(symmetry_.mirror_dof[Dof("l_thigh", 0)], Dof("r_thigh", 0));
  EXPECT_EQ(symmetry_.mirror_sign[Dof("l_thigh", 0)], 1.0);
  EXPECT_EQ(symmetry_.mirror_sign[Dof("l_thigh", 1)], -1.0);
  EXPECT_EQ(symmetry_.mirror_sign[Dof("l_thigh", 2)], -1.0);
  EXPECT_EQ(symmetry_.mirror_sign[Dof("l_shin", 0)], 1.0);
  EXPECT_EQ(symmetry_.mirror_sign[Dof("l_forearm", 0)], -1.0);
}

TEST_F(KinematicJumpsTest, SwappedLimbsAreTheMirrorImagesOfTheOtherSide) {
  for (uint32_t seed = 1; seed <= 5; ++seed) {
    BodyParams body;
    body.body_pose = RandomLimbPose(seed);
    BodyParams swapped = body;
    swapped.body_pose = SwapLimbs(skel_, symmetry_, body.body_pose, {0, 1});
    const Eigen::Vector3d mirror(-1, 1, 1);  // the body frame's sagittal plane is x = 0
    for (const char* joint : {"forearm", "hand", "shin", "foot"}) {
      const std::string l = std::string("l_") + joint, r = std::string("r_") + joint;
      EXPECT_LT((Position(swapped, l) - mirror.cwiseProduct(Position(body, r))).norm(), 1e-9)
          << l << " seed " << seed;
      EXPECT_LT((Position(swapped, r) - mirror.cwiseProduct(Position(body, l))).norm(), 1e-9)
          << r << " seed " << seed;
    }
    // Twice is the identity; one pair leaves the other pair's limbs alone.
    EXPECT_LT((SwapLimbs(skel_, symmetry_, swapped.body_pose, {0, 1}) - body.body_pose).norm(),
              1e-12);
    BodyParams legs = body;
    legs.body_pose = SwapLimbs(skel_, symmetry_, body.body_pose, {1});
    EXPECT_LT((Position(legs, "l_hand") - Position(body, "l_hand")).norm(), 1e-12);
    EXPECT_GT((Position(legs, "l_foot") - Position(body, "l_foot")).norm(), 1e-3);
  }
}

TEST_F(KinematicJumpsTest, TheRootTwistJumpTurnsThePelvisBackToTheBody) {
  // The pelvis turned 0.5 rad away, the spine and the hips twisted back: every part but the
  // pelvis faces the original way.
  BodyParams body;
  body.transl = Eigen::Vector3d(0.3, -0.2, 0.01);
  body.global_orient = Eigen::Vector3d(0, 0, 1.2 + 0.5);
  body.body_pose = RandomLimbPose(3);
  for (const char* joint : {"chest", "l_thigh", "r_thigh"}) body.body_pose[Dof(joint, 2)] = -0.5;
  body.body_pose[Dof("chest", 0)] = body.body_pose[Dof("chest", 1)] = 0.0;
  body.body_pose[Dof("l_thigh", 0)] = body.body_pose[Dof("l_thigh", 1)] = 0.0;
  body.body_pose[Dof("r_thigh", 0)] = body.body_pose[Dof("r_thigh", 1)] = 0.0;
  const std::optional<BodyParams> jump = RootTwistJump(skel_, Eigen::Vector3d::UnitZ(), body);
  ASSERT_TRUE(jump.has_value());
  EXPECT_LT((jump->global_orient - Eigen::Vector3d(0, 0, 1.2)).norm(), 1e-9);
  // The twists vanish (the thighs' re-aiming adds a little).
  EXPECT_NEAR(jump->body_pose[Dof("chest", 2)], 0.0, 1e-4);
  for (const char* joint : {"l_thigh", "r_thigh"})
    EXPECT_NEAR(jump->body_pose[Dof(joint, 2)], 0.0, 0.01) << joint;
  EXPECT_EQ(jump->transl, body.transl);
  // The torso, the arms and the head stay where they were; the hip joints on the pelvis move and
  // the thighs turn to keep the knees where they were.
  for (const char* joint : {"head", "l_hand", "r_forearm"})
    EXPECT_LT((Position(*jump, joint) - Position(body, joint)).norm(), 1e-6) << joint;
  for (const char* side : {"l_", "r_"}) {
    const std::string hip = std::string(side) + "thigh", knee = std::string(side) + "shin";
    EXPECT_GT((Position(*jump, hip) - Position(body, hip)).norm(), 0.02) << side;
    EXPECT_LT((Position(*jump, knee) - Position(body, knee)).norm(), 0.005) << side;
  }

  // No jump without a twist; the full list is the untwisted body and its three limb swaps.
  EXPECT_FALSE(RootTwistJump(skel_, Eigen::Vector3d::UnitZ(), *jump).has_value());
  EXPECT_EQ(KinematicJumps(skel_, symmetry_, Eigen::Vector3d::UnitZ(), body).size(), 4u);
  EXPECT_EQ(KinematicJumps(skel_, symmetry_, Eigen::Vector3d::UnitZ(), *jump).size(), 3u);
}

TEST_F(KinematicJumpsTest, TheRootTwistJumpKeepsAStridesKnees) {
  // A stride (one thigh forward, one back) under a pelvis turned 0.4 rad against its spine and
  // hips. Taking the twist off each hip's angle about the up axis would swing the flexed thighs
  // sideways about the vertical; the jump keeps every part's world rotation instead, and turns
  // each thigh to point at where its knee was though the hip joint moved round the root (the
  // knee cannot stay exactly: the thigh's length along the hip's move is kept).
  BodyParams body;
  body.global_orient = Eigen::Vector3d(0, 0, -0.7 + 0.4);
  body.body_pose = Eigen::VectorXd::Zero(skel_.NumPoseDofs());
  body.body_pose[Dof("l_thigh", 0)] = 0.45;
  body.body_pose[Dof("r_thigh", 0)] = -0.35;
  body.body_pose[Dof("l_shin", 0)] = -0.4;
  for (const char* joint : {"chest", "l_thigh", "r_thigh"}) body.body_pose[Dof(joint, 2)] = -0.4;
  const std::optional<BodyParams> jump = RootTwistJump(skel_, Eigen::Vector3d::UnitZ(), body);
  ASSERT_TRUE(jump.has_value());
  EXPECT_LT((jump->global_orient - Eigen::Vector3d(0, 0, -0.7)).norm(), 1e-9);
  EXPECT_NEAR(jump->body_pose[Dof("chest", 2)], 0.0, 1e-4);
  for (const char* side : {"l_", "r_"}) {
    const std::string hip = std::string(side) + "thigh", knee = std::string(side) + "shin";
    const double hip_moved = (Position(*jump, hip) - Position(body, hip)).norm();
    EXPECT_GT(hip_moved, 0.02) << side;
    EXPECT_LT((Position(*jump, knee) - Position(body, knee)).norm(), 0.5 * hip_moved) << side;
  }
  // The old rule (δ off each twist angle) swings the forward knee sideways, further than the hip
  // moved.
  BodyParams old = body;
  old.global_orient = jump->global_orient;
  for (const char* joint : {"chest", "l_thigh", "r_thigh"}) old.body_pose[Dof(joint, 2)] = 0;
  EXPECT_GT((Position(old, "l_shin") - Position(body, "l_shin")).norm(),
            (Position(old, "l_thigh") - Position(body, "l_thigh")).norm());
}

TEST_F(KinematicJumpsTest, AHeadingTurnTurnsTheWholeBodyAboutItsRoot) {
  BodyParams body;
  body.transl = Eigen::Vector3d(0.3, -0.2, 0.01);
  body.global_orient = Eigen::Vector3d(0.05, -0.03, 1.2);
  body.body_pose = RandomLimbPose(5);
  const std::vector<BodyParams> turns =
      HeadingTurns(Eigen::Vector3d::UnitZ(), body, {0.25, -0.5});
  ASSERT_EQ(turns.size(), 2u);
  const Eigen::Vector3d root = Position(body, "pelvis");
  for (size_t t = 0; t < turns.size(); ++t) {
    const double angle = t == 0 ? 0.25 : -0.5;
    EXPECT_EQ(turns[t].body_pose, body.body_pose);
    EXPECT_EQ(turns[t].transl, body.transl);
    const Eigen::Matrix3d turn = AxisRotation(2, angle);
    for (const char* joint : {"head", "l_hand", "r_foot", "l_shin"}) {
      const Eigen::Vector3d expected = root + turn * (Position(body, joint) - root);
      EXPECT_LT((Position(turns[t], joint) - expected).norm(), 1e-9) << joint << " by " << angle;
    }
    for (const char* joint : {"l_hand", "r_foot"})  // off the axis: they do move
      EXPECT_GT((Position(turns[t], joint) - Position(body, joint)).norm(), 0.02) << joint;
  }
}

TEST(KinematicJumps, NoMirrorPairsWithoutSidesOrMatchingDofs) {
  std::vector<Joint> joints = HumanJoints();
  // The right leg's knee bends about another axis: the legs are no longer mirror images.
  joints[kRightShin].dofs[0].axis = 1;
  const Skeleton skel = Skeleton::Create(joints).value();
  const LimbSymmetry sym = FindLimbSymmetry(skel, HumanAnatomy(skel), Eigen::Vector3d::UnitZ());
  EXPECT_EQ(sym.chains.size(), 4u);
  ASSERT_EQ(sym.mirror_pairs.size(), 1u);
  EXPECT_EQ(skel.joint(sym.chains[sym.mirror_pairs[0].first][0]).name, "l_upper_arm");
  for (Joint& j : joints)
    if (j.name.rfind("l_", 0) == 0 || j.name.rfind("r_", 0) == 0) j.name = "side_" + j.name;
  const Skeleton plain = Skeleton::Create(joints).value();
  const LimbSymmetry none = FindLimbSymmetry(plain, HumanAnatomy(plain), Eigen::Vector3d::UnitZ());
  EXPECT_TRUE(none.chains.empty());
  // An anatomy that says nothing has no limbs either.
  EXPECT_TRUE(FindLimbSymmetry(skel, SkeletonAnatomy(), Eigen::Vector3d::UnitZ()).chains.empty());
  BodyParams body;
  body.body_pose = Eigen::VectorXd::Zero(plain.NumPoseDofs());
  EXPECT_TRUE(LimbSwapJumps(plain, none, body).empty());
}

}  // namespace
}  // namespace scape
