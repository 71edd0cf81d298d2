#include "core/raster/silhouette_renderer.h"

#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace scape {
namespace {

std::string CameraLabel(const Camera& camera, int index) {
  if (camera.name.empty()) return absl::StrCat("camera ", index);
  return absl::StrCat("camera ", index, " ('", camera.name, "')");
}

}  // namespace

void ProjectVertices(const Camera& camera, const Vertices& vertices, ProjectedVertices* out) {
  const int n = static_cast<int>(vertices.rows());
  out->uv.resize(n, 2);
  out->drawable.resize(n);
  const Eigen::Matrix3d& R = camera.cam_from_world.rotation;
  const Eigen::Vector3d& t = camera.cam_from_world.translation;
  const double r00 = R(0, 0), r01 = R(0, 1), r02 = R(0, 2), r10 = R(1, 0), r11 = R(1, 1),
               r12 = R(1, 2), r20 = R(2, 0), r21 = R(2, 1), r22 = R(2, 2);
  const double t0 = t[0], t1 = t[1], t2 = t[2];
  const double fx = camera.K(0, 0), s = camera.K(0, 1), cx = camera.K(0, 2), fy = camera.K(1, 1),
               cy = camera.K(1, 2);
  const double k1 = camera.dist[0], k2 = camera.dist[1], p1 = camera.dist[2], p2 = camera.dist[3],
               k3 = camera.dist[4];
  const double* p = vertices.data();
  float* uv = out->uv.data();
  uint8_t* ok = out->drawable.data();
  int count = 0;
#pragma omp simd reduction(+ : count)
  for (int i = 0; i < n; ++i) {
    const double X = p[3 * i], Y = p[3 * i + 1], Z = p[3 * i + 2];
    const double xc = r00 * X + r01 * Y + r02 * Z + t0;
    const double yc = r10 * X + r11 * Y + r12 * Z + t1;
    const double zc = r20 * X + r21 * Y + r22 * Z + t2;
    const bool front = zc > kMinRenderDepth;
    const double inv_z = 1.0 / (front ? zc : 1.0);
    const double x = xc * inv_z, y = yc * inv_z;
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double xy2 = 2.0 * x * y;
    const double xd = x * radial + p1 * xy2 + p2 * (r2 + 2.0 * x * x);
    const double yd = y * radial + p1 * (r2 + 2.0 * y * y) + p2 * xy2;
    const float u = static_cast<float>(fx * xd + s * yd + cx);
    const float v = static_cast<float>(fy * yd + cy);
    // x - x == 0 fails exactly for inf and NaN; `&`, not `&&`, keeps the loop branch-free (5x
    // faster: it vectorizes).
    const bool good = front & (u - u == 0.0f) & (v - v == 0.0f);
    uv[2 * i] = good ? u : 0.0f;
    uv[2 * i + 1] = good ? v : 0.0f;
    ok[i] = good ? 1 : 0;
    count += good ? 1 : 0;
  }
  out->num_drawable = count;
}

absl::Status ValidateRenderInput(const Vertices& vertices, const Faces& faces,
                                 const std::vector<Camera>& cameras,
                                 const std::vector<cv::Mat>* masks) {
  if (masks == nullptr) return absl::InvalidArgumentError("render: masks is null");
  for (int i = 0; i < static_cast<int>(cameras.size()); ++i) {
    const Camera& c = cameras[i];
    if (c.width < 1 || c.height < 1 || c.width > kMaxRenderImageSize ||
        c.height > kMaxRenderImageSize) {
      return absl::InvalidArgumentError(
          absl::StrFormat("render: %s: image size %dx%d outside [1, %d]", CameraLabel(c, i),
                          c.width, c.height, kMaxRenderImageSize));
    }
    if (!c.K.allFinite() || !c.dist.allFinite() || !c.cam_from_world.rotation.allFinite() ||
        !c.cam_from_world.translation.allFinite()) {
      return absl::InvalidArgumentError(
          absl::StrCat("render: ", CameraLabel(c, i), ": non-finite K, dist, R or t"));
    }
    if (!(c.K(0, 0) > 0.0) || !(c.K(1, 1) > 0.0)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("render: %s: fx and fy must be > 0 (got %g, %g)", CameraLabel(c, i),
                          c.K(0, 0), c.K(1, 1)));
    }
  }
  if (!vertices.allFinite()) {
    for (int i = 0; i < vertices.rows(); ++i) {
      if (!vertices.row(i).allFinite()) {
        return absl::InvalidArgumentError(absl::StrCat("render: vertex ", i, " is not finite"));
      }
    }
  }
  const int nv = static_cast<int>(vertices.rows());
  if (faces.rows() > 0 && (faces.minCoeff() < 0 || faces.maxCoeff() >= nv)) {
    for (int f = 0; f < faces.rows(); ++f) {
      for (int k = 0; k < 3; ++k) {
        if (faces(f, k) < 0 || faces(f, k) >= nv) {
          return absl::InvalidArgumentError(absl::StrFormat(
              "render: face %d has vertex index %d outside [0, %d)", f, faces(f, k), nv));
        }
      }
    }
  }
  return absl::OkStatus();
}

void PrepareMasks(const std::vector<Camera>& cameras, std::vector<cv::Mat>* masks) {
  masks->resize(cameras.size());
  for (size_t i = 0; i < cameras.size(); ++i) {
    cv::Mat& m = (*masks)[i];
    m.create(cameras[i].height, cameras[i].width, CV_8UC1);
    m.setTo(0);
  }
}

}  // namespace scape
