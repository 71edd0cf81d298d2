#include "core/camera/rig_transforms.h"

#include <algorithm>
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

absl::StatusOr<UpEstimate> EstimateUp(const CameraRig& rig, double snap_deg) {
  if (rig.cameras.empty()) return absl::InvalidArgumentError("up from the cameras: no cameras");
  Eigen::Vector3d image_up = Eigen::Vector3d::Zero();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Camera& c : rig.cameras) {
    image_up -= c.cam_from_world.rotation.row(1).transpose();
    centroid += c.Center();
  }
  image_up /= rig.NumCameras();
  centroid /= rig.NumCameras();
  if (!(image_up.norm() > 0.3))
    return absl::InvalidArgumentError(absl::StrFormat(
        "up from the cameras: their image-up directions disagree (mean length %.2f); give the up "
        "direction",
        image_up.norm()));
  image_up.normalize();
  // Level cameras (no roll) have the world's up in the plane of their image-up and optical axes,
  // perpendicular to their image x-axis: up is the direction most nearly perpendicular to all the
  // x-axes, the tie (cameras all facing one way) broken toward the mean image-up.
  Eigen::Matrix3d scatter = -1e-3 * rig.NumCameras() * image_up * image_up.transpose();
  for (const Camera& c : rig.cameras) {
    const Eigen::Vector3d x = c.cam_from_world.rotation.row(0).transpose();
    scatter += x * x.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(scatter);
  Eigen::Vector3d level = eigen.eigenvectors().col(0);
  image_up = level.dot(image_up) < 0 ? Eigen::Vector3d(-level) : level;
  constexpr double kDeg = M_PI / 180.0;
  UpEstimate out;
  out.up = image_up;
  out.method = "image up";
  if (rig.NumCameras() >= 3) {
    Eigen::MatrixXd centred(rig.NumCameras(), 3);
    for (int i = 0; i < rig.NumCameras(); ++i)
      centred.row(i) = (rig.cameras[i].Center() - centroid).transpose();
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(centred, Eigen::ComputeThinV);
    const Eigen::Vector3d s = svd.singularValues();
    Eigen::Vector3d normal = svd.matrixV().col(2);
    if (normal.dot(image_up) < 0) normal = -normal;
    const double angle = std::acos(std::clamp(normal.dot(image_up), -1.0, 1.0)) / kDeg;
    if (s[2] < 0.25 * s[1] && s[1] > 0.25 * s[0] && angle < 30.0) {
      out.up = normal;
      out.method = "camera ring";
      out.agreement_deg = angle;
    }
  }
  for (int axis = 0; axis < 3; ++axis) {
    const double c = out.up[axis];
    if (std::acos(std::min(1.0, std::abs(c))) < snap_deg * kDeg) {
      out.up = Eigen::Vector3d::Unit(axis) * (c > 0 ? 1.0 : -1.0);
      out.snapped_to = absl::StrCat(c > 0 ? "+" : "-", std::string(1, "XYZ"[axis]));
    }
  }
  return out;
}

}  // namespace scape
