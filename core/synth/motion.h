#pragma once

// Motions and placement for synthetic captures: joint-angle sequences in a skeleton's DOFs, and
// where a body stands in a rig's capture volume.

#include <random>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/body/body_params.h"
#include "core/body/skeleton.h"
#include "core/camera/camera.h"
#include "core/geometry/mesh.h"

namespace scape {

// Motions in a skeleton's DOFs for synthetic sequences.
enum class MotionKind {
  kWalk,    // walking in place, a gait cycle every kWalkCycleFrames (needs the human skeleton)
  kRandom,  // smooth random motion: key poses within 60% of the joint limits every
            // kRandomKeyFrames frames, eased between (zero velocity at the keys), slow turning
};
inline constexpr int kWalkCycleFrames = 24;
inline constexpr int kRandomKeyFrames = 12;

// "walk" or "random"; InvalidArgument otherwise.
absl::StatusOr<MotionKind> ParseMotionKind(const std::string& name);

// `frames` (>= 1) consecutive poses: body_pose within the limits, global_orient a heading about +Z
// (random for the sequence, slowly turning for kRandom), transl 0, betas empty. kWalk needs the
// joints of HumanJoints (l_thigh, l_shin, l_foot, l_upper_arm, l_forearm and r_…, chest).
absl::StatusOr<std::vector<BodyParams>> SampleMotion(const Skeleton& skeleton, MotionKind kind,
                                                     int frames, std::mt19937_64& rng);

// The point of the floor the rig looks at: the least-squares intersection of the optical axes,
// projected on z = 0 (world). For a ring, its centre. Parallel axes (a single camera): the point 3
// m ahead along the mean axis, projected.
Eigen::Vector3d CaptureVolumeCentre(const CameraRig& rig);

// The translation that stands a body on the floor at `centre`: moves the vertices' centroid
// horizontally onto centre's (x, y) and the lowest vertex to z = centre.z().
Eigen::Vector3d StandingOffset(const Vertices& vertices, const Eigen::Vector3d& centre);

}  // namespace scape
