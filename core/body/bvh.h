#pragma once

// Biovision Hierarchy (BVH) motion files: a reader of any file and a writer of a skeleton's motion
// (a fitted sequence's per-frame parameters), for animation tools and motion libraries.
//
// The format. HIERARCHY: a ROOT and nested JOINTs, each with an OFFSET (its rest position relative
// to its parent's, file units, in the parent's rest frame) and CHANNELS (translations and rotations
// along the file's X, Y, Z axes); a leaf may end in an "End Site" with an OFFSET only. MOTION:
// "Frames: n", "Frame Time: dt" (seconds), then n lines with one value per channel, joints in file
// order. Rest frames are world-aligned: a joint's local rotation is the product of its rotation
// channels in the order listed, R_local = R(axis_1, θ_1) · R(axis_2, θ_2) · …, angles in degrees
// (AxisRotation's sense), and forward kinematics is
//   world_rotation_j = world_rotation_parent · R_local_j,
//   position_j = position_parent + world_rotation_parent · (OFFSET_j + position channels_j).
// The reader and the writer share these conventions (BvhMotion::LocalRotation, RotationToEulerZxy).
//
// What the writer writes. One ROOT/JOINT per skeleton joint, named as in the skeleton (whitespace
// and braces replaced by '_'), depth-first from the root with children in ascending index order
// (the MOTION values follow the same order). OFFSETs are the rest bones of the *subject*
// (`rest_joints`, e.g. the joints regressed from the fitted shape in the rest pose): a joint's rest
// position minus its parent's. The ROOT's OFFSET is 0 and its position channels carry its absolute
// position. Leaves end in an "End Site" whose OFFSET is half the leaf's own bone, a display stub
// that carries no data. Channels: the ROOT has "Xposition Yposition Zposition Zrotation Xrotation
// Yrotation", every other joint "Zrotation Xrotation Yrotation" (whatever its DOFs; the joints'
// frames and DOF axes do not matter, the local rotation matrices are written):
// R_local = Rz(a)·Rx(b)·Ry(c), degrees. Per frame: the root's position (rest root + transl) and
// each joint's parent_from_part rotation (the root's: global_orient) of Skeleton::Pose, so that
// the file's forward kinematics reproduces SkeletonPose::joint_positions (the skeleton's rotations
// act in the body frame about the rest joints, which is exactly BVH's world-aligned rest frames).
// Euler angles are continuous along the motion: of the two decompositions of each rotation, and
// the multiples of 360° added to its angles, the one nearest the previous frame's is written; at
// gimbal lock (b = ±90°) c keeps its previous value and a takes the rest.
//
// The writer's axes and units: by default the file is Y-up, the customary BVH frame with the
// character facing +Z and its left at +X: file = M · project with M = [[−1, 0, 0], [0, 0, 1],
// [0, 1, 0]] (a proper rotation: project +Z up → file +Y, +Y forward → +Z, +X right → −X), and
// rotations M·R·Mᵀ. BvhAxes::kZUp keeps the project's axes (+Z up, facing +Y). Lengths are in
// centimetres by default (BvhOptions::units_per_metre).

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/body/body_params.h"
#include "core/body/skeleton.h"

namespace scape {

// A BVH channel: a translation or a rotation along one of the file's axes, named in files
// "Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation".
enum class BvhChannel { kXposition, kYposition, kZposition, kXrotation, kYrotation, kZrotation };

// The channel's name in a file, e.g. "Zrotation".
const char* BvhChannelName(BvhChannel channel);
// True for the three rotation channels.
bool IsBvhRotation(BvhChannel channel);
// The file axis of a channel: 0 = X, 1 = Y, 2 = Z.
int BvhChannelAxis(BvhChannel channel);

// A joint of a BVH hierarchy.
struct BvhJoint {
  std::string name;
  int parent = -1;  // index into BvhMotion::joints; −1 for the ROOT
  // Rest position relative to the parent's (the ROOT's: in the file's frame), file units.
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  std::vector<BvhChannel> channels;  // in file order
  int first_channel = 0;             // index of the joint's first value in a frame's values
  // The OFFSET of the joint's End Site, file units; absent when it has none.
  std::optional<Eigen::Vector3d> end_site;
};

// A parsed BVH file.
struct BvhMotion {
  std::vector<BvhJoint> joints;  // file (depth-first) order: every joint follows its parent
  int num_channels = 0;          // values per frame, the joints' channels in order
  int num_frames = 0;            // >= 0
  double frame_time_s = 0;       // seconds between frames
  std::vector<double> values;    // num_frames by num_channels, row-major; rotations in degrees

  // The value of channel `c` (of all the frame's channels) in `frame`.
  double Value(int frame, int c) const {
    return values[static_cast<size_t>(frame) * num_channels + c];
  }
  // Joint j's local rotation in `frame`: its rotation channels multiplied in file order, file axes.
  Eigen::Matrix3d LocalRotation(int frame, int j) const;
  // Joint j's translation from its parent in `frame`, before the parent's rotation: its OFFSET plus
  // its position channels, file units.
  Eigen::Vector3d LocalTranslation(int frame, int j) const;
};

// Parses BVH text. `source` (a file name) starts every error message; InvalidArgument names the
// line and what was expected there.
absl::StatusOr<BvhMotion> ParseBvh(absl::string_view text, absl::string_view source);

// Reads and parses a BVH file; errors name the file.
absl::StatusOr<BvhMotion> ReadBvh(const std::string& path);

enum class BvhAxes {
  kYUp,  // the customary BVH frame: file = M · project (see above)
  kZUp,  // the project's body/world frame unchanged
};

// How the writer maps the project's frame and units onto the file's.
struct BvhOptions {
  BvhAxes axes = BvhAxes::kYUp;
  double units_per_metre = 100.0;  // file length units per metre (100: centimetres), > 0
  // Names the bad field.
  absl::Status Validate() const;
};

// The BVH text of a motion: `rest_joints` (#J by 3, metres, body frame) are the subject's joint
// positions in the rest pose, `frames` the per-frame parameters in the skeleton's DOFs (betas are
// ignored), `frame_time_s` the time between frames (> 0, seconds). InvalidArgument names the frame
// and field at fault (a body_pose of the wrong size, a non-finite value).
absl::StatusOr<std::string> BvhString(
    const Skeleton& skeleton,
    const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& rest_joints,
    const std::vector<BodyParams>& frames, double frame_time_s, const BvhOptions& options = {});

// Writes BvhString(...) to `path`; errors also name the file.
absl::Status WriteBvh(const std::string& path, const Skeleton& skeleton,
                      const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& rest_joints,
                      const std::vector<BodyParams>& frames, double frame_time_s,
                      const BvhOptions& options = {});

// Euler angles (a, b, c), radians, with R = Rz(a)·Rx(b)·Ry(c) (the writer's "Zrotation Xrotation
// Yrotation" channels): of the equivalent triples (the decomposition with b in [−π/2, π/2], the one
// with π − b, and either plus multiples of 2π) the one nearest `previous` (zeros for a first frame:
// every angle then lies in [−π, π]).
Eigen::Vector3d RotationToEulerZxy(const Eigen::Matrix3d& rotation,
                                   const Eigen::Vector3d& previous);

}  // namespace scape
