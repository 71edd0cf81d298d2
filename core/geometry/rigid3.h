#pragma once

// Rigid transforms of 3D space, named target_from_source as DESIGN.md's frames are
// (`cam_from_world`): x_b = b_from_a * x_a.

#include <Eigen/Core>

namespace scape {

// A rigid transform b_from_a: x_b = rotation · x_a + translation.
struct Rigid3d {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // proper rotation (orthonormal, det +1)
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();   // origin of frame a in frame b, metres

  // The point `x_a` (frame a, metres) in frame b.
  Eigen::Vector3d operator*(const Eigen::Vector3d& x_a) const {
    return rotation * x_a + translation;
  }
  // a_from_b: rotation Rᵀ, translation −Rᵀ·t.
  Rigid3d Inverse() const {
    Rigid3d a_from_b;
    a_from_b.rotation = rotation.transpose();
    a_from_b.translation = -rotation.transpose() * translation;
    return a_from_b;
  }
};

}  // namespace scape
