#pragma once

// Kinematic jumps, and the limbs of a skeleton with their left–right mirror symmetry.
//
// A limb chain is a joint off the body's midline whose parent lies on it, with its descendants off
// the midline (the sides of SkeletonAnatomy): the arms and the legs of a human skeleton.
// Partitioned sampling searches each chain on its own (core/fit/body_fitter.h).
//
// Kinematic jumps (after Sminchisescu & Triggs, "Kinematic jump processes for monocular 3D human
// tracking", CVPR 2003): some discrete changes of pose leave the silhouettes nearly unchanged, so a
// search that has settled in one mode cannot reach the other by small steps. From silhouettes the
// classic one is the exchange of the two legs (or arms) of a walk: the left leg forward and the
// right back casts, from cameras in front, behind and to the sides, nearly the silhouettes of the
// right leg forward and the left back. LimbSwapJumps proposes those exchanges. The other is a
// twist of the root against its children: the pelvis, a small part of every silhouette, can turn
// away from the body while the spine and the hips twist back, so the torso and the legs keep their
// headings; RootTwistJump turns the root back to its children. The fitter polishes each jump and
// keeps whichever explains the images best.
//
// Mirroring: with M the reflection across the body's sagittal plane (normal n, the lateral axis), a
// rotation R about axis a by θ mirrors to M·R·M, the rotation about M·a by −θ. For joint j with
// DOF axis a_k (column of its rest frame) and its mirror joint j' whose DOF k has axis
// b_k = s_k·M·a_k (s_k = ±1), the mirrored angle is φ_k = −s_k·θ_k. Pairs whose DOFs do not line
// up this way are not treated as mirror images.

#include <optional>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "core/body/body_params.h"
#include "core/body/human_skeleton.h"
#include "core/body/skeleton.h"

namespace scape {

// Joints of each limb chain of the skeleton (the sides of `anatomy`), root first, in skeleton
// order.
std::vector<std::vector<int>> LimbChains(const Skeleton& skeleton, const SkeletonAnatomy& anatomy);

// A skeleton's limb chains and which of them mirror each other (FindLimbSymmetry).
struct LimbSymmetry {
  std::vector<std::vector<int>> chains;  // LimbChains
  // Chains that mirror each other (left, right), in chain order of the left one.
  std::vector<std::pair<int, int>> mirror_pairs;
  // For every body_pose entry of a mirrored chain: its mirror entry and the sign of the mapping
  // (φ = sign·θ); −1 and 0 for entries outside mirrored chains.
  std::vector<int> mirror_dof;
  std::vector<double> mirror_sign;
};

// The skeleton's limb chains, and which of them mirror each other across the plane through the
// body's up axis `up` that separates the left joints from the right ones (a left joint pairs with
// its mirror in `anatomy` when their rest positions mirror within 2 cm and their DOFs mirror as
// above).
LimbSymmetry FindLimbSymmetry(const Skeleton& skeleton, const SkeletonAnatomy& anatomy,
                              const Eigen::Vector3d& up);

// body_pose with the chains of the mirror pairs `pairs` (indices into mirror_pairs) exchanged:
// each chain takes the mirror image of the other's angles, clamped into its own limits.
Eigen::VectorXd SwapLimbs(const Skeleton& skeleton, const LimbSymmetry& symmetry,
                          const Eigen::VectorXd& body_pose, const std::vector<int>& pairs);

// The kinematic jumps of a body: one body per non-empty subset of the mirror pairs, with those
// pairs swapped (for a human: arms, legs, both). Everything but body_pose is kept.
std::vector<BodyParams> LimbSwapJumps(const Skeleton& skeleton, const LimbSymmetry& symmetry,
                                      const BodyParams& body);

// The root-twist jump: the root turned about the body's up axis `up` by δ, the mean of the angles
// its children's DOFs about `up` add. Each child of the root keeps its world rotation (its angles
// solved by Skeleton::AnglesFor), so the twists vanish; a child with a single joint below it (a
// thigh) then turns by the least rotation to point at where that joint (the knee) was, since the
// root's turn moved the child's own joint (the hip) around the root. Clamped into the limits.
// Taking δ off each twist angle instead would be right only for unbent hips: under a stride it
// swings the flexed thighs sideways about the vertical. Nothing when no child of the root has a
// DOF about `up` or |δ| < 0.05 rad.
std::optional<BodyParams> RootTwistJump(const Skeleton& skeleton, const Eigen::Vector3d& up,
                                        const BodyParams& body);

// The body turned about the up axis through its root by each of `angles` (radians), its pose kept.
// A cold search sees the heading only through the torso's outline, which hardly changes over
// 15–30°, and settles that far off with the limbs bent to make up for it; from such a body no
// small step reaches the right heading, because every limb would have to move with it.
std::vector<BodyParams> HeadingTurns(const Eigen::Vector3d& up, const BodyParams& body,
                                     const std::vector<double>& angles);

// Every jump of a body: its root-twist jump (when there is one), then the limb swaps of the
// untwisted body (mirroring the hip rotations that make up for a twisted root would turn the legs
// the wrong way).
std::vector<BodyParams> KinematicJumps(const Skeleton& skeleton, const LimbSymmetry& symmetry,
                                       const Eigen::Vector3d& up, const BodyParams& body);

}  // namespace scape
