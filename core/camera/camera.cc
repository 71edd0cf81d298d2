#include "core/camera/camera.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <string>
#include <unordered_map>

#include <Eigen/Dense>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace scape {
namespace {

// The scalars of one camera's projection, unpacked once for the per-point loop.
struct Projector {
  explicit Projector(const Camera& c)
      : fx(c.K(0, 0)),
        s(c.K(0, 1)),
        cx(c.K(0, 2)),
        fy(c.K(1, 1)),
        cy(c.K(1, 2)),
        k1(c.dist[0]),
        k2(c.dist[1]),
        p1(c.dist[2]),
        p2(c.dist[3]),
        k3(c.dist[4]),
        R(c.cam_from_world.rotation),
        t(c.cam_from_world.translation) {}

  // Pixel (u, v) of the camera-frame point (xc, yc, zc).
  void FromCam(double xc, double yc, double zc, double* u, double* v) const {
    const double inv_z = 1.0 / zc;
    const double x = xc * inv_z;
    const double y = yc * inv_z;
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double xy2 = 2.0 * x * y;
    const double xd = x * radial + p1 * xy2 + p2 * (r2 + 2.0 * x * x);
    const double yd = y * radial + p1 * (r2 + 2.0 * y * y) + p2 * xy2;
    *u = fx * xd + s * yd + cx;
    *v = fy * yd + cy;
  }

  // ∂(u, v)/∂(xc, yc, zc) at a camera-frame point.
  Eigen::Matrix<double, 2, 3> JacobianFromCam(double xc, double yc, double zc) const {
    const double inv_z = 1.0 / zc;
    const double x = xc * inv_z;
    const double y = yc * inv_z;
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double dradial = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3);  // ∂radial/∂r²
    // ∂(xd, yd)/∂(x, y).
    const double dxx = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x;
    const double dxy = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
    const double dyx = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
    const double dyy = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x;
    // ∂(u, v)/∂(x, y).
    const double ux = fx * dxx + s * dyx, uy = fx * dxy + s * dyy;
    const double vx = fy * dyx, vy = fy * dyy;
    // (x, y) = (xc, yc) / zc.
    Eigen::Matrix<double, 2, 3> j;
    j << ux * inv_z, uy * inv_z, -(ux * x + uy * y) * inv_z,  //
        vx * inv_z, vy * inv_z, -(vx * x + vy * y) * inv_z;
    return j;
  }

  double fx, s, cx, fy, cy, k1, k2, p1, p2, k3;
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
};

std::string Label(const Camera& camera, int index) {
  if (camera.name.empty()) return absl::StrCat("camera ", index);
  return absl::StrCat("camera '", camera.name, "'");
}

absl::Status CameraError(const Camera& camera, int index, absl::string_view field,
                         absl::string_view problem) {
  return absl::InvalidArgumentError(absl::StrCat(Label(camera, index), ": ", field, ": ", problem));
}

absl::Status ValidateCamera(const Camera& c, int index) {
  if (c.width <= 0 || c.height <= 0) {
    return CameraError(c, index, c.width <= 0 ? "width" : "height",
                       absl::StrCat("image size must be > 0 (got ", c.width, "x", c.height, ")"));
  }
  if (!c.K.allFinite()) return CameraError(c, index, "K", "has non-finite entries");
  if (c.K(1, 0) != 0.0 || c.K(2, 0) != 0.0 || c.K(2, 1) != 0.0 || c.K(2, 2) != 1.0) {
    return CameraError(
        c, index, "K",
        absl::StrFormat("must be [fx s cx; 0 fy cy; 0 0 1] (got last rows "
                        "[%g %g %g; %g %g %g])",
                        c.K(1, 0), c.K(1, 1), c.K(1, 2), c.K(2, 0), c.K(2, 1), c.K(2, 2)));
  }
  if (!(c.K(0, 0) > 0.0)) {
    return CameraError(c, index, "K", absl::StrCat("fx must be > 0 (got ", c.K(0, 0), ")"));
  }
  if (!(c.K(1, 1) > 0.0)) {
    return CameraError(c, index, "K", absl::StrCat("fy must be > 0 (got ", c.K(1, 1), ")"));
  }
  const double cx = c.K(0, 2), cy = c.K(1, 2);
  if (cx < -0.5 || cx > c.width - 0.5 || cy < -0.5 || cy > c.height - 0.5) {
    return CameraError(c, index, "K",
                       absl::StrFormat("principal point (%g, %g) lies outside the %dx%d image", cx,
                                       cy, c.width, c.height));
  }
  if (!c.dist.allFinite()) return CameraError(c, index, "dist", "has non-finite entries");
  const Eigen::Matrix3d& R = c.cam_from_world.rotation;
  if (!R.allFinite()) return CameraError(c, index, "R", "has non-finite entries");
  const double orthogonality =
      (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = R.determinant();
  if (orthogonality > 1e-6 || det < 0.0) {
    return CameraError(c, index, "R",
                       absl::StrFormat("not a proper rotation (max |R^T R - I| = %.3g, det = %.6g)",
                                       orthogonality, det));
  }
  if (!c.cam_from_world.translation.allFinite())
    return CameraError(c, index, "t", "has non-finite entries");
  return absl::OkStatus();
}

}  // namespace

Eigen::Vector2d Camera::Project(const Eigen::Vector3d& world) const {
  const Eigen::Vector3d xc = cam_from_world * world;
  Eigen::Vector2d uv;
  Projector(*this).FromCam(xc.x(), xc.y(), xc.z(), &uv.x(), &uv.y());
  return uv;
}

Camera Camera::Scaled(double factor) const {
  Camera out = *this;
  out.width = static_cast<int>(std::lround(width * factor));
  out.height = static_cast<int>(std::lround(height * factor));
  // u' = (u + 0.5) f − 0.5 for u = fx x + s y + cx and v = fy y + cy.
  out.K(0, 0) = K(0, 0) * factor;
  out.K(0, 1) = K(0, 1) * factor;
  out.K(1, 1) = K(1, 1) * factor;
  out.K(0, 2) = (K(0, 2) + 0.5) * factor - 0.5;
  out.K(1, 2) = (K(1, 2) + 0.5) * factor - 0.5;
  return out;
}

Eigen::Matrix<double, 2, 3> Camera::ProjectJacobian(const Eigen::Vector3d& world) const {
  const Projector p(*this);
  const Eigen::Vector3d c = p.R * world + p.t;
  return p.JacobianFromCam(c.x(), c.y(), c.z()) * p.R;
}

void ProjectPoints(const Camera& camera, const Vertices& world, Pixels* pixels,
                   Eigen::VectorXd* depths) {
  const Projector p(camera);
  const Eigen::Index n = world.rows();
  pixels->resize(n, 2);
  if (depths != nullptr) depths->resize(n);
  const Eigen::Matrix3d& R = p.R;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double X = world(i, 0), Y = world(i, 1), Z = world(i, 2);
    const double xc = R(0, 0) * X + R(0, 1) * Y + R(0, 2) * Z + p.t[0];
    const double yc = R(1, 0) * X + R(1, 1) * Y + R(1, 2) * Z + p.t[1];
    const double zc = R(2, 0) * X + R(2, 1) * Y + R(2, 2) * Z + p.t[2];
    p.FromCam(xc, yc, zc, &(*pixels)(i, 0), &(*pixels)(i, 1));
    if (depths != nullptr) (*depths)[i] = zc;
  }
}

int CameraRig::Find(const std::string& name) const {
  for (int i = 0; i < NumCameras(); ++i) {
    if (cameras[i].name == name) return i;
  }
  return -1;
}

absl::Status CameraRig::Validate() const {
  if (cameras.empty()) return absl::InvalidArgumentError("rig: has no cameras");
  if (!up.allFinite() || std::abs(up.norm() - 1.0) > 1e-6) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "rig: up: must be a finite unit vector (got (%g, %g, %g))", up.x(), up.y(), up.z()));
  }
  std::unordered_map<std::string, int> seen;
  for (int i = 0; i < NumCameras(); ++i) {
    const Camera& c = cameras[i];
    if (c.name.empty()) return CameraError(c, i, "name", "is empty");
    const bool safe = c.name.size() <= 64 && c.name[0] != '.' &&
                      std::all_of(c.name.begin(), c.name.end(), [](char ch) {
                        return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' ||
                               ch == '-' || ch == '.';
                      });
    if (!safe)
      return CameraError(c, i, "name",
                         "must be 1 to 64 letters, digits, '_', '-' or '.', not starting with '.' "
                         "(camera names name files)");
    const auto [it, inserted] = seen.emplace(c.name, i);
    if (!inserted) {
      return CameraError(c, i, "name",
                         absl::StrCat("duplicates camera ", it->second, " (cameras ", it->second,
                                      " and ", i, " share the name)"));
    }
    if (absl::Status s = ValidateCamera(c, i); !s.ok()) return s;
  }
  return absl::OkStatus();
}

absl::Status CameraRig::CheckInFront(const std::vector<Eigen::Vector3d>& world_points) const {
  for (int i = 0; i < NumCameras(); ++i) {
    const Camera& c = cameras[i];
    for (size_t j = 0; j < world_points.size(); ++j) {
      const Eigen::Vector3d& x = world_points[j];
      const double depth = c.Depth(x);
      if (!(depth > 0.0)) {
        return absl::InvalidArgumentError(
            absl::StrFormat("%s: point %d (%g, %g, %g) is not in front of the camera (depth %g m)",
                            Label(c, i), static_cast<int>(j), x.x(), x.y(), x.z(), depth));
      }
    }
  }
  return absl::OkStatus();
}

Camera LookAtCamera(const Eigen::Vector3d& position, const Eigen::Vector3d& target, int width,
                    int height, double f) {
  Camera c;
  c.width = width;
  c.height = height;
  c.K << f, 0, (width - 1) / 2.0, 0, f, (height - 1) / 2.0, 0, 0, 1;
  const Eigen::Vector3d forward = (target - position).normalized();
  const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down = forward.cross(right);
  Eigen::Matrix3d& R = c.cam_from_world.rotation;
  R.row(0) = right.transpose();
  R.row(1) = down.transpose();
  R.row(2) = forward.transpose();
  c.cam_from_world.translation = -R * position;
  return c;
}

}  // namespace scape
