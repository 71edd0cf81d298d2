#pragma once

#include <vector>

#include <Eigen/Core>

#include "core/body/skeleton.h"

namespace scape {

// The project's human kinematic tree: 15 rigid parts, each moved by the joint of the same name.
//   pelvis (root) ─ chest ─ head
//                 │       ├ l_upper_arm ─ l_forearm ─ l_hand   (and r_…)
//                 ├ l_thigh ─ l_shin ─ l_foot                  (and r_…)
// DOFs (Euler, in this order, about the body axes +X right, +Y forward, +Z up; rest pose a T-pose
// with the arms along ±X): chest x,y,z; head x,y,z; shoulders x,y,z; elbows z (flexion) and x
// (forearm twist); wrists y, z; hips x,y,z; knees x; ankles x, z: 32 body_pose values in all.
// Limits are those of a flexible adult; a positive x angle of the chest or head bends it backwards
// (the top turns towards −Y), a positive hip x angle swings the thigh forward. Rest positions are
// those of an average adult of `height` metres standing on z = 0, centred on the Z axis.
std::vector<Joint> HumanJoints(double height = 1.75);

// The named indices of HumanJoints().
enum HumanPart {
  kPelvis = 0,
  kChest,
  kHead,
  kLeftUpperArm,
  kLeftForearm,
  kLeftHand,
  kRightUpperArm,
  kRightForearm,
  kRightHand,
  kLeftThigh,
  kLeftShin,
  kLeftFoot,
  kRightThigh,
  kRightShin,
  kRightFoot,
  kNumHumanParts
};

// The DOF angles of shoulder joint `upper_arm` (its first child the elbow) that hang the arm
// `below` radians under the horizontal in the frontal plane, then swing it `swing` radians about
// the body's lateral axis +X (positive: the hand forward, towards +Y), whatever the skeleton's
// rest pose and DOF frames: the T-pose here (`below` is the y angle, `swing` the x angle), or the
// MakeHuman rig's A-pose, its arms 48° down already and its shoulder frames turned with them, where
// setting the y angle to 70° would put the arm into the body. Not clamped into the limits; empty
// for a joint without a child.
Eigen::VectorXd HangingArmAngles(const Skeleton& skeleton, int upper_arm, double below,
                                 double swing);

// The side of the body a joint lies on.
enum class BodySide { kMidline, kLeft, kRight };

// What the generic fitter needs to know of a skeleton beyond its tree and limits, as data (core/fit
// reads no joint names): the side each joint lies on and its mirror image, the DOFs a stride
// moves, and the pose a cold search starts from. Empty vectors say nothing: every joint on the
// midline, none mirrored, no stride, the rest pose.
struct SkeletonAnatomy {
  std::vector<BodySide> sides;   // one per joint
  std::vector<int> mirrors;      // one per joint: the joint on the other side it mirrors, or −1
  std::vector<int> stride_dofs;  // body_pose entries a stride moves, ascending
  Eigen::VectorXd relaxed_pose;  // #DOF radians: a cold search's mean pose
};

// The anatomy of a skeleton whose joints are named as HumanJoints names them (the MakeHuman rig's
// are too): "l_…" joints lie on the left and "r_…" ones on the right, the rest on the midline;
// l_X and r_X mirror each other; a stride moves each thigh's DOF about its x axis (the hip's
// flexion); the relaxed pose is RelaxedPose. Any other skeleton gets an anatomy with every joint
// on the midline.
SkeletonAnatomy HumanAnatomy(const Skeleton& skeleton);

// The cold start's pose for a human skeleton (#DOF radians): the rest pose with the upper arms
// hanging 70° below the horizontal in the frontal plane (HangingArmAngles, whatever the rest pose:
// the T-pose of HumanJoints or the MakeHuman rig's A-pose), clamped into their limits, so that the
// torso stage of a hierarchical search is not misled by raised arms; the rest pose (zeros) for a
// skeleton without l_upper_arm and r_upper_arm.
Eigen::VectorXd RelaxedPose(const Skeleton& skeleton);

}  // namespace scape
