#pragma once

// MakeHuman poses: the shipped BVH poses retargeted onto the default rig, poses sampled in our
// skeleton's DOFs, and the rig's pose that realizes our parameters (core/databases/makehuman.h,
// "Skeleton and posing"). Internal to the MakeHuman importer.

#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/body/body_params.h"
#include "core/body/skeleton.h"
#include "core/databases/makehuman.h"
#include "core/databases/makehuman_rig.h"

namespace scape::makehuman_internal {

// The body frame from MakeHuman's BVH frame (Z up, facing −Y, left +X): (X, Y, Z) → (−X, −Y, Z).
Eigen::Matrix3d BodyFromBvh();

// The poses of one BVH file (one per frame, named "bvh/<stem>", or "bvh/<stem>/<frame>" when it
// has several): its joints' rotations matched to the rig's bones by name, in the body frame. A BVH
// joint the rig lacks passes its rotation on to its children; a bone the file lacks follows its
// parent. InvalidArgument when the file has no frames, or misses the root or half the bones.
absl::StatusOr<std::vector<MakeHumanPose>> ReadBvhPoses(const std::string& path,
                                                        const std::string& stem, const Rig& rig);

// The poses of every `data_dir`/poses/*.bvh, by file name; none (and a warning) without that
// folder.
absl::StatusOr<std::vector<MakeHumanPose>> ReadPoseFolder(const std::string& data_dir,
                                                          const Rig& rig);

// A body_pose of `skeleton` (our human skeleton's DOFs) drawn from MakeHumanGenerator::SamplePose's
// mixture of activities, clamped into the joint limits.
Eigen::VectorXd SampleBodyPose(const Skeleton& skeleton, std::mt19937_64& rng);

// MakeHumanGenerator::PoseFromParams: each of `skeleton`'s joint rotations on its driving bone,
// the clavicles taking kShoulderRhythm of the shoulders'. InvalidArgument names a bad field of
// `params`.
absl::StatusOr<MakeHumanPose> PoseFromParams(const Rig& rig, const Skeleton& skeleton,
                                             const BodyParams& params);

}  // namespace scape::makehuman_internal
