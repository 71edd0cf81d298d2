#pragma once

// Calibrated cameras (seed: scape-shape-and-pose-from-images §5; conventions of DESIGN.md):
//   x_cam = R · X_world + t          (cam_from_world: R its rotation, t its translation, metres)
//   (x, y) = (x_cam / z, y_cam / z), r² = x² + y²
//   x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²)
//   y_d = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y
//   (u, v) = (fx x_d + s y_d + cx, fy y_d + cy)      pixels; (0, 0) is the top-left pixel's centre
// exactly as cv::projectPoints with the 5-coefficient distortion model (and a skew s, which
// OpenCV's K also carries in K(0,1)).

#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/geometry/rigid3.h"

namespace scape {

struct Camera {
  std::string name;
  int width = 0;  // image size, pixels
  int height = 0;
  // Intrinsics: K = [fx s cx; 0 fy cy; 0 0 1] (pixels) and distortion (k1 k2 p1 p2 k3).
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  Eigen::Matrix<double, 5, 1> dist = Eigen::Matrix<double, 5, 1>::Zero();
  // Extrinsics: x_cam = cam_from_world * X_world (rotation proper, translation in metres).
  Rigid3d cam_from_world;

  // World position of the camera centre, −Rᵀt (the translation of cam_from_world's inverse).
  Eigen::Vector3d Center() const { return cam_from_world.Inverse().translation; }
  // Pixel coordinates of a world point (distortion included); the point must be in front (z > 0).
  Eigen::Vector2d Project(const Eigen::Vector3d& world) const;
  // ∂(u, v)/∂X of Project at a world point (distortion included), pixels per metre; the point
  // must be in front (z > 0).
  Eigen::Matrix<double, 2, 3> ProjectJacobian(const Eigen::Vector3d& world) const;
  // Depth of a world point along the optical axis (z of x_cam), metres.
  double Depth(const Eigen::Vector3d& world) const {
    return cam_from_world.rotation.row(2).dot(world) + cam_from_world.translation.z();
  }
  // The camera for an image scaled by `factor` (0.5 = half resolution): K scaled about the pixel
  // centre convention ((u + 0.5)·f − 0.5), sizes rounded; extrinsics and distortion unchanged.
  Camera Scaled(double factor) const;
};

// Cameras of one capture rig, with the world's up axis (unit vector, default +Z).
struct CameraRig {
  std::vector<Camera> cameras;
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();

  int NumCameras() const { return static_cast<int>(cameras.size()); }
  // Index of the named camera, or −1.
  int Find(const std::string& name) const;
  // Checks every camera (names unique, 1..64 of [A-Za-z0-9_.-] not starting with '.': they name
  // files, so a rig from outside can never point a write elsewhere; image size > 0; fx, fy > 0;
  // finite K, dist and cam_from_world; its rotation proper to 1e-6; principal point inside the
  // image) and the up axis; the message names the camera and the field (cam_from_world's rotation
  // and translation as the rig files name them: R, t).
  absl::Status Validate() const;
  // Checks that every point lies in front of every camera (z > 0); names the camera.
  absl::Status CheckInFront(const std::vector<Eigen::Vector3d>& world_points) const;
};

// Pixel coordinates, one row (u, v) per point (#P by 2), pixels.
using Pixels = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

// Projects every row of `world` (#P by 3, world frame, metres) with `camera` exactly as
// Camera::Project: `pixels` is resized to #P by 2; `depths` (optional) to #P, the z of x_cam in
// metres. Points must be in front of the camera (z > 0) for their pixels to mean anything; no
// allocation beyond resizing the outputs.
void ProjectPoints(const Camera& camera, const Vertices& world, Pixels* pixels,
                   Eigen::VectorXd* depths = nullptr);

// A distortion-free camera at `position` (world, metres) looking at `target` with the world's +Z
// up in the image (image y down, no roll), focal length `f` pixels, principal point at the image
// centre. `position` must not lie straight above or below `target`.
Camera LookAtCamera(const Eigen::Vector3d& position, const Eigen::Vector3d& target, int width,
                    int height, double f);

}  // namespace scape
