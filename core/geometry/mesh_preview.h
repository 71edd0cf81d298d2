#pragma once

// Quick looks at meshes: flat-shaded orthographic views painted back to front (no GPU, no GL),
// for checking generated bodies, poses and fits by eye.

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "core/geometry/mesh.h"

namespace scape {

struct PreviewOptions {
  int view_width = 300;   // pixels per view
  int view_height = 450;  // pixels
  // Views about the +Z (up) axis, degrees: 0 looks at the front (along −Y onto a body facing +Y).
  std::vector<double> view_angles_deg = {0, 90, 180, 35};
  // Per mesh, per face, a value in [0, 1] painted from blue (0) through green to red (1), e.g. an
  // error map; a mesh whose row is missing or not one per face keeps the labels' colours or the
  // grey.
  std::vector<std::vector<double>> face_heat;
};

// Paints each mesh (one row per mesh) in each view (one column per view), all at one scale, into a
// BGR image. `face_colors`, when non-empty for a mesh, gives a part label per face to colour by.
cv::Mat RenderMeshPreview(const std::vector<TriMesh>& meshes,
                          const std::vector<std::vector<int>>& face_labels = {},
                          const PreviewOptions& options = {});

// RenderMeshPreview written to a PNG.
absl::Status WriteMeshPreview(const std::string& path, const std::vector<TriMesh>& meshes,
                              const std::vector<std::vector<int>>& face_labels = {},
                              const PreviewOptions& options = {});

}  // namespace scape
