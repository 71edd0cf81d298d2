#pragma once

// Rigs moved between world frames, and ring rigs for synthetic captures (conventions of DESIGN.md:
// cam_from_world, metres, +Z up by default).

#include <string>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/camera/camera.h"

namespace scape {

// A similarity transform world_from_file: X_world = scale · rotation · X_file + translation.
struct Similarity3 {
  double scale = 1.0;  // > 0, world units (metres) per file unit
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // proper rotation
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();   // world frame, metres

  Eigen::Vector3d Apply(const Eigen::Vector3d& x_file) const {
    return scale * (rotation * x_file) + translation;
  }
};

// The rig expressed in the new world frame: every camera's cam_from_world becomes
// R' = R·Qᵀ, t' = s·t − R'·d (Q = rotation, s = scale, d = translation; the camera frame is scaled
// with the world, so pixels are unchanged: camera'.Project(T.Apply(X)) == camera.Project(X)); up'
// = Q·up. Fails on a non-positive or non-finite scale or an improper rotation.
absl::StatusOr<CameraRig> TransformRig(const CameraRig& rig, const Similarity3& world_from_file);

// `count` cameras evenly spaced on the horizontal circle of `radius` (metres) about the vertical
// axis through `target`, at height z = `camera_height` (world, +Z up), camera i at azimuth
// 2π·i/count, each looking at `target` with image y pointing down (world up is image −v) and no
// roll; pinhole without distortion, fx = fy from `horizontal_fov_deg` over `width`, principal point
// at the image centre ((width − 1)/2, (height − 1)/2). Names "cam00", "cam01", ... For synthetic
// captures; the cameras must not sit straight above or below the target (radius > 0).
CameraRig MakeRingRig(int count, double radius, double camera_height, const Eigen::Vector3d& target,
                      int width, int height, double horizontal_fov_deg);

// The world's up direction told by a rig whose file does not say it: the normal of the plane the
// camera centres lie in (the studio's ring), when they span a plane (≥ 3 cameras, the smallest
// spread of their centres under a quarter of the middle one, the middle over a quarter of the
// largest) and that normal lies within 30° of the cameras' image up, signed by it; otherwise the
// cameras' image up itself: the direction most nearly perpendicular to every camera's image x-axis
// (level cameras, no roll), on the side of their mean image-up direction (−Rᵀ·ŷ, the image's −v
// axis in the world; ties, as of cameras all facing one way, broken toward it). A
// result within `snap_deg` of a file axis (±X, ±Y, ±Z) is snapped to it: calibration tools put the
// world's axes along gravity. Fails when the cameras' image-up directions disagree (their mean
// shorter than 0.3: cameras rolled every way).
struct UpEstimate {
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();  // unit, in the rig's frame
  std::string method;                             // "camera ring" or "image up"
  double agreement_deg = 0;  // angle between the ring's normal and the mean image up, degrees
  std::string snapped_to;    // "+Z", "-Y", ... when snapped, else ""
};
absl::StatusOr<UpEstimate> EstimateUp(const CameraRig& rig, double snap_deg = 3.0);

}  // namespace scape
