#include "server/model_engine.h"

namespace scape::server {

absl::StatusOr<std::vector<cv::Mat>> ModelEngine::RenderBody(const BodyParams& params,
                                                             const std::vector<Camera>& cameras,
                                                             BodyMesh* body) const {
  BodyMesh own;
  BodyMesh& b = body != nullptr ? *body : own;
  if (absl::Status s = synthesizer->Synthesize(params, &b); !s.ok()) return s;
  std::vector<cv::Mat> masks;
  if (absl::Status s = renderer->Render(b.vertices, model->template_mesh.faces, cameras, &masks);
      !s.ok())
    return s;
  return masks;
}

}  // namespace scape::server
