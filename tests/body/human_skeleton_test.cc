#include "core/body/human_skeleton.h"

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/testing/test_util.h"

namespace scape {
namespace {

TEST(HumanAnatomy, ReadsSidesMirrorsAndTheStrideOffTheJointNames) {
  const Skeleton skel = Skeleton::Create(HumanJoints()).value();
  const SkeletonAnatomy a = HumanAnatomy(skel);
  ASSERT_EQ(a.sides.size(), static_cast<size_t>(kNumHumanParts));
  ASSERT_EQ(a.mirrors.size(), static_cast<size_t>(kNumHumanParts));
  for (const int j : {kPelvis, kChest, kHead}) {
    EXPECT_EQ(a.sides[j], BodySide::kMidline) << j;
    EXPECT_EQ(a.mirrors[j], -1) << j;
  }
  const std::pair<int, int> pairs[] = {
      {kLeftUpperArm, kRightUpperArm}, {kLeftForearm, kRightForearm}, {kLeftHand, kRightHand},
      {kLeftThigh, kRightThigh},       {kLeftShin, kRightShin},       {kLeftFoot, kRightFoot}};
  for (const auto& [left, right] : pairs) {
    EXPECT_EQ(a.sides[left], BodySide::kLeft) << left;
    EXPECT_EQ(a.sides[right], BodySide::kRight) << right;
    EXPECT_EQ(a.mirrors[left], right);
    EXPECT_EQ(a.mirrors[right], left);
  }
  // The stride: each hip's flexion, the thigh's first DOF (about x).
  EXPECT_EQ(a.stride_dofs,
            (std::vector<int>{skel.DofOffset(kLeftThigh), skel.DofOffset(kRightThigh)}));
  EXPECT_EQ(a.relaxed_pose, RelaxedPose(skel));

  // A skeleton named otherwise has every joint on the midline, no stride and the rest pose.
  std::vector<Joint> joints = HumanJoints();
  for (Joint& j : joints) j.name = "part_" + j.name;
  const Skeleton other = Skeleton::Create(joints).value();
  const SkeletonAnatomy none = HumanAnatomy(other);
  for (const BodySide s : none.sides) EXPECT_EQ(s, BodySide::kMidline);
  EXPECT_TRUE(none.stride_dofs.empty());
  EXPECT_EQ(none.relaxed_pose, Eigen::VectorXd::Zero(other.NumPoseDofs()));
}

TEST(RelaxedPose, HangsTheArmsOfTheHumanSkeletonWhateverItsRestPose) {
  // The T-pose of HumanJoints and an A-pose like the MakeHuman rig's (arms 48° down at rest).
  for (const std::vector<Joint>& joints : {HumanJoints(), testing::APoseHumanJoints()}) {
    const Skeleton skel = Skeleton::Create(joints).value();
    BodyParams p;
    p.body_pose = RelaxedPose(skel);
    const SkeletonPose posed = skel.Pose(p);
    for (const char* hand : {"l_hand", "r_hand"}) {
      const int h = skel.FindJoint(hand), s = skel.joint(h).parent;
      const int shoulder = skel.joint(s).parent;
      const Eigen::Vector3d arm =
          (posed.joint_positions.row(h) - posed.joint_positions.row(shoulder))
              .transpose()
              .normalized();
      EXPECT_NEAR(arm.z(), -std::sin(70 * std::numbers::pi / 180), 1e-9) << hand;  // 70° down
      EXPECT_GT(arm.x() * (hand[0] == 'l' ? -1 : 1), 0.3) << hand;  // outside the body
    }
  }
}

}  // namespace
}  // namespace scape
