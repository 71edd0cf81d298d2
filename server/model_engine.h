#pragma once

// The model engine of a daemon: what every fit shares, built once at start and read-only after.

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "core/body/synthesizer.h"
#include "core/camera/camera.h"
#include "core/fit/sequence_fitter.h"
#include "core/raster/silhouette_renderer.h"
#include "server/metrics.h"

namespace scape::server {

// The model, loaded once and read-only, its synthesizer (for result meshes and Render), the
// silhouette renderer, the fit options a request's unset fields take, and the metrics fits record.
struct ModelEngine {
  std::shared_ptr<const ScapeModel> model;
  // Where the model came from ("(in process)" when it was given to Daemon::Start).
  std::string model_path;
  std::shared_ptr<SilhouetteRenderer> renderer;
  // The renderer's --renderer name ("cpu", "osmesa").
  std::string renderer_name;
  std::unique_ptr<Synthesizer> synthesizer;
  // FitOptions fields a request leaves unset.
  SequenceFitOptions defaults;
  Metrics* metrics = nullptr;

  // Full-resolution silhouettes of a body in `cameras`, one per camera (CV_8UC1, 255 = body); the
  // synthesized body goes to `body` when it is not null.
  absl::StatusOr<std::vector<cv::Mat>> RenderBody(const BodyParams& params,
                                                  const std::vector<Camera>& cameras,
                                                  BodyMesh* body = nullptr) const;
};

}  // namespace scape::server
