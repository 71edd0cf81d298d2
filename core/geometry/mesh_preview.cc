#include "core/geometry/mesh_preview.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/geometry/mesh_ops.h"

namespace scape {

cv::Mat RenderMeshPreview(const std::vector<TriMesh>& meshes,
                          const std::vector<std::vector<int>>& face_labels,
                          const PreviewOptions& o) {
  const int nviews = static_cast<int>(o.view_angles_deg.size());
  const int rows = std::max<int>(1, static_cast<int>(meshes.size()));
  cv::Mat canvas(rows * o.view_height, nviews * o.view_width, CV_8UC3, cv::Scalar(255, 255, 255));
  // One scale for all meshes: the largest extent.
  double extent = 1e-9;
  for (const TriMesh& m : meshes) {
    if (m.NumVertices() == 0) continue;
    extent = std::max(
        extent, (m.vertices.colwise().maxCoeff() - m.vertices.colwise().minCoeff()).maxCoeff());
  }
  const double scale = 0.9 * std::min(o.view_width, o.view_height) / extent;
  for (int row = 0; row < static_cast<int>(meshes.size()); ++row) {
    const TriMesh& m = meshes[row];
    if (m.NumFaces() == 0) continue;
    const Vertices normals = FaceNormals(m);
    const Eigen::RowVector3d centre =
        (m.vertices.colwise().maxCoeff() + m.vertices.colwise().minCoeff()) / 2;
    const std::vector<int>* labels =
        row < static_cast<int>(face_labels.size()) && !face_labels[row].empty() ? &face_labels[row]
                                                                                : nullptr;
    const std::vector<double>* heat =
        row < static_cast<int>(o.face_heat.size()) &&
                static_cast<int>(o.face_heat[row].size()) == m.NumFaces()
            ? &o.face_heat[row]
            : nullptr;
    for (int view = 0; view < nviews; ++view) {
      const double a = o.view_angles_deg[view] * std::numbers::pi / 180.0;
      // Camera looks along its +Y; world rotated about Z so that the body's front faces it.
      Eigen::Matrix3d r;
      r << std::cos(a), std::sin(a), 0, -std::sin(a), std::cos(a), 0, 0, 0, 1;
      r = Eigen::Vector3d(-1, -1, 1).asDiagonal() * r;  // look at the front (−Y side) first
      std::vector<std::pair<double, int>> order;
      order.reserve(m.NumFaces());
      for (int f = 0; f < m.NumFaces(); ++f) {
        double depth = 0;
        for (int k = 0; k < 3; ++k)
          depth += (r * (m.vertices.row(m.faces(f, k)) - centre).transpose()).y();
        order.emplace_back(depth, f);
      }
      std::sort(order.begin(), order.end(),
                [](const auto& x, const auto& y) { return x.first > y.first; });
      const cv::Point origin(view * o.view_width + o.view_width / 2,
                             row * o.view_height + o.view_height / 2);
      for (const auto& [depth, f] : order) {
        const Eigen::Vector3d n = r * normals.row(f).transpose();
        if (n.y() > 0) continue;  // back face
        const double shade = 0.3 + 0.7 * std::clamp(-0.8 * n.y() + 0.4 * n.z(), 0.0, 1.0);
        cv::Scalar color(140 * shade, 170 * shade, 210 * shade);
        if (labels != nullptr) {
          const int l = (*labels)[f];
          const double hue = std::fmod(l * 0.618034, 1.0);
          color = cv::Scalar(255 * shade * (0.4 + 0.6 * std::abs(std::sin(6.2832 * hue))),
                             255 * shade * (0.4 + 0.6 * std::abs(std::sin(6.2832 * (hue + 0.33)))),
                             255 * shade * (0.4 + 0.6 * std::abs(std::sin(6.2832 * (hue + 0.66)))));
        }
        if (heat != nullptr) {
          const double t = std::clamp((*heat)[f], 0.0, 1.0);
          color = cv::Scalar(255 * shade * (1 - t), 255 * shade * (1 - std::abs(2 * t - 1)),
                             255 * shade * t);
        }
        cv::Point pts[3];
        for (int k = 0; k < 3; ++k) {
          const Eigen::Vector3d p = r * (m.vertices.row(m.faces(f, k)) - centre).transpose();
          pts[k] = origin + cv::Point(static_cast<int>(std::lround(p.x() * scale)),
                                      static_cast<int>(std::lround(-p.z() * scale)));
        }
        cv::fillConvexPoly(canvas, pts, 3, color, cv::LINE_AA);
      }
    }
  }
  return canvas;
}

absl::Status WriteMeshPreview(const std::string& path, const std::vector<TriMesh>& meshes,
                              const std::vector<std::vector<int>>& face_labels,
                              const PreviewOptions& options) {
  const cv::Mat image = RenderMeshPreview(meshes, face_labels, options);
  try {
    if (!cv::imwrite(path, image))
      return absl::InternalError(absl::StrCat(path, ": cannot write the image"));
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat(path, ": ", e.what()));
  }
  return absl::OkStatus();
}

}  // namespace scape
