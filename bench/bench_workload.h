#pragma once

// The synthetic work the daemon benchmarks share: a model (a file, or a 60 × 40 tube when none is
// named) and a 4-camera ring of a body swaying frame by frame, as masks and as the PNG frames
// StreamFit takes.

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "core/body/scape_model.h"
#include "core/camera/camera.h"
#include "scape/v1/fitting_service.pb.h"

namespace scape::bench {

struct Workload {
  std::shared_ptr<const ScapeModel> model;
  CameraRig rig;
  std::vector<std::vector<cv::Mat>> masks;  // per frame, per camera (CV_8UC1, 255 = body)
  std::vector<v1::Frame> frames;            // the same as PNGs, indices 0..n−1 at 30 fps
};

// The model at `path`, or (empty path) a tube model of 60 rings × 40 segments, 3 parts, 3 betas.
absl::StatusOr<std::shared_ptr<const ScapeModel>> LoadBenchModel(const std::string& path);

// `frames` frames of the model's mean body standing in the rig's volume, drifting 1 cm per frame
// back and forth over 60 cm with every joint angle swaying (0.15 rad), seen by 4 cameras of width ×
// height pixels (a ring sized for a tube model when `tube`, for a person otherwise).
Workload MakeWorkload(std::shared_ptr<const ScapeModel> model, int frames, int width, int height,
                      bool tube);

}  // namespace scape::bench
