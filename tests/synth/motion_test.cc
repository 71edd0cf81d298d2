#include "core/synth/motion.h"

#include <cmath>
#include <numbers>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/body/human_skeleton.h"
#include "core/camera/rig_transforms.h"
#include "tests/testing/test_util.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

TEST(Motion, WithinLimitsAndSmooth) {
  const Skeleton skel = *Skeleton::Create(HumanJoints());
  for (MotionKind kind : {MotionKind::kWalk, MotionKind::kRandom}) {
    std::mt19937_64 rng(11);
    auto motion = SampleMotion(skel, kind, 40, rng);
    ASSERT_TRUE(motion.ok()) << motion.status();
    ASSERT_EQ(motion->size(), 40u);
    double max_step = 0, range = 0;
    for (size_t f = 0; f < motion->size(); ++f) {
      const BodyParams& p = (*motion)[f];
      ASSERT_EQ(p.body_pose.size(), skel.NumPoseDofs());
      Eigen::VectorXd clamped = p.body_pose;
      skel.ClampToLimits(&clamped);
      EXPECT_EQ(clamped, p.body_pose);
      if (f > 0) {
        max_step =
            std::max(max_step, (p.body_pose - (*motion)[f - 1].body_pose).cwiseAbs().maxCoeff());
        max_step = std::max(max_step, (p.global_orient - (*motion)[f - 1].global_orient).norm());
      }
      range = std::max(range, (p.body_pose - (*motion)[0].body_pose).cwiseAbs().maxCoeff());
    }
    EXPECT_LT(max_step, 0.35) << static_cast<int>(kind);  // radians per frame
    EXPECT_GT(range, 0.3) << static_cast<int>(kind);      // it does move
    std::mt19937_64 again(11);
    EXPECT_EQ((*SampleMotion(skel, kind, 40, again))[17].body_pose, (*motion)[17].body_pose);
  }
  std::mt19937_64 rng(1);
  EXPECT_FALSE(SampleMotion(skel, MotionKind::kWalk, 0, rng).ok());
  // The walk's arms hang 70° down and swing forward and back in the sagittal plane, whatever the
  // rig's rest pose: on an A-pose rig (the MakeHuman one) lowering the shoulder's y DOF by 70°
  // as on the T-pose would put the arms into the body.
  const Skeleton apose = *Skeleton::Create(testing::APoseHumanJoints());
  for (const Skeleton* s : {&skel, &apose}) {
    std::mt19937_64 walk_rng(3);
    auto walk = SampleMotion(*s, MotionKind::kWalk, 24, walk_rng);
    ASSERT_TRUE(walk.ok()) << walk.status();
    double forward = 0, back = 0;
    for (const BodyParams& p : *walk) {
      BodyParams still = p;
      still.global_orient.setZero();
      const SkeletonPose posed = s->Pose(still);
      for (const int j : {kLeftUpperArm, kRightUpperArm}) {
        const double side = j == kLeftUpperArm ? -1.0 : 1.0;
        // In the chest's frame (the walk twists the chest).
        const Eigen::Vector3d bone =
            posed.world_rotations[kChest].transpose() *
            (posed.joint_positions.row(j + 1) - posed.joint_positions.row(j))
                .transpose()
                .normalized();
        EXPECT_NEAR(side * bone.x(), std::cos(70 * std::numbers::pi / 180), 1e-9);  // outside
        forward = std::max(forward, bone.y());
        back = std::min(back, bone.y());
      }
    }
    EXPECT_GT(forward, 0.35);  // sin(70°)·sin(25°) at the top of the swing
    EXPECT_LT(back, -0.35);
  }
  EXPECT_FALSE(ParseMotionKind("dance").ok());
  // Walking needs the human skeleton's joints.
  std::vector<Joint> chain(2);
  chain[0].name = "root";
  chain[1].name = "tip";
  chain[1].parent = 0;
  chain[1].dofs = {{0, -1, 1}};
  const Skeleton tube = *Skeleton::Create(chain);
  EXPECT_THAT(SampleMotion(tube, MotionKind::kWalk, 3, rng).status().message(), HasSubstr("l_"));
  EXPECT_TRUE(SampleMotion(tube, MotionKind::kRandom, 3, rng).ok());
}

TEST(Placement, VolumeCentreAndStandingOffset) {
  const CameraRig rig = MakeRingRig(5, 3.0, 1.5, Eigen::Vector3d(0.3, -0.2, 1.0), 160, 120, 60);
  const Eigen::Vector3d c = CaptureVolumeCentre(rig);
  EXPECT_NEAR((c - Eigen::Vector3d(0.3, -0.2, 0)).norm(), 0, 1e-9);
  Vertices v(3, 3);
  v << 1, 1, 0.5, 3, 1, 2.0, 2, 4, 1.0;
  const Eigen::Vector3d d = StandingOffset(v, c);
  Vertices placed = v.rowwise() + d.transpose();
  EXPECT_NEAR(placed.col(2).minCoeff(), 0, 1e-12);
  EXPECT_NEAR(placed.col(0).mean(), 0.3, 1e-12);
  EXPECT_NEAR(placed.col(1).mean(), -0.2, 1e-12);
}

}  // namespace
}  // namespace scape
