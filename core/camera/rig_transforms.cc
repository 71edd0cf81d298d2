#include "core/camera/rig_transforms.h"

#include <cmath>
#include <utility>

#include <Eigen/Dense>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace scape {

absl::StatusOr<CameraRig> TransformRig(const CameraRig& rig, const Similarity3& world_from_file) {
  const double s = world_from_file.scale;
  const Eigen::Matrix3d& Q = world_from_file.rotation;
  const Eigen::Vector3d& d = world_from_file.translation;
  if (!std::isfinite(s) || !(s > 0.0)) {
    return absl::InvalidArgumentError(absl::StrCat("similarity: scale must be > 0 (got ", s, ")"));
  }
  if (!Q.allFinite() || (Q.transpose() * Q - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 || Q.determinant() < 0.0) {
    return absl::InvalidArgumentError("similarity: rotation is not a proper rotation");
  }
  if (!d.allFinite()) return absl::InvalidArgumentError("similarity: translation not finite");
  CameraRig out = rig;
  for (Camera& camera : out.cameras) {
    Rigid3d& cam_from_world = camera.cam_from_world;
    const Eigen::Matrix3d R = cam_from_world.rotation * Q.transpose();
    cam_from_world.translation = s * cam_from_world.translation - R * d;
    cam_from_world.rotation = R;
  }
  out.up = (Q * rig.up).normalized();
  return out;
}

CameraRig MakeRingRig(int count, double radius, double camera_height, const Eigen::Vector3d& target,
                      int width, int height, double horizontal_fov_deg) {
  CameraRig rig;
  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  const double half_fov = 0.5 * horizontal_fov_deg * M_PI / 180.0;
  const double focal = 0.5 * width / std::tan(half_fov);
  for (int i = 0; i < count; ++i) {
    const double azimuth = 2.0 * M_PI * i / count;
    const Eigen::Vector3d center(target.x() + radius * std::cos(azimuth),
                                 target.y() + radius * std::sin(azimuth), camera_height);
    // Camera axes in the world: z forward (towards the target), x right, y = z × x down.
    const Eigen::Vector3d z = (target - center).normalized();
    Eigen::Vector3d x = z.cross(up);
    x = x.norm() > 1e-12 ? x.normalized() : Eigen::Vector3d::UnitX();
    const Eigen::Vector3d y = z.cross(x);
    Camera camera;
    camera.name = absl::StrFormat("cam%02d", i);
    camera.width = width;
    camera.height = height;
    camera.K << focal, 0.0, 0.5 * (width - 1), 0.0, focal, 0.5 * (height - 1), 0.0, 0.0, 1.0;
    Eigen::Matrix3d& R = camera.cam_from_world.rotation;
    R.row(0) = x.transpose();
    R.row(1) = y.transpose();
    R.row(2) = z.transpose();
    camera.cam_from_world.translation = -R * center;
    rig.cameras.push_back(std::move(camera));
  }
  return rig;
}

}  // namespace scape
