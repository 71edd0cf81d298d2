#pragma once

#include <Eigen/Core>

namespace scape {

// Rotation matrix of an axis-angle vector (direction = axis, norm = angle in radians); exact near
// 0.
Eigen::Matrix3d AxisAngleToMatrix(const Eigen::Vector3d& axis_angle);

// Axis-angle vector of a rotation matrix, angle in [0, π].
Eigen::Vector3d MatrixToAxisAngle(const Eigen::Matrix3d& rotation);

// Rotation by `angle` radians about coordinate axis `axis` (0 = x, 1 = y, 2 = z).
Eigen::Matrix3d AxisRotation(int axis, double angle);

}  // namespace scape
