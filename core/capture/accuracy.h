#pragma once

// Accuracy of fitted frames against a synthetic capture's ground truth (seed:
// scape-shape-and-pose-from-images §6, which reports silhouette precision/recall and height). The
// joint error is over the joints both sides name (MPJPE, world metres → millimetres); the vertex
// error needs the truth's body in the model's template correspondence (same vertex count) and is
// the mean distance between corresponding vertices.

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "absl/status/statusor.h"
#include "core/capture/capture.h"
#include "core/fit/sequence_fitter.h"
#include "core/geometry/mesh.h"

namespace scape {

struct FrameAccuracy {
  int frame = 0;
  std::optional<double> mpjpe_mm;  // when the truth has joints shared with the fit
  int joints_compared = 0;
  // Each shared joint's error, in the truth's order: which parts of the body are off.
  std::vector<std::pair<std::string, double>> joint_error_mm;
  std::optional<double> vertex_error_mm;  // when the truth's body is in correspondence
  std::optional<double> height_error_mm;  // |fitted "height" − truth height_m|, when both known
  // The turn about +Z (the models' up) between the fitted and the true root's forward (+Y)
  // directions, degrees in [0, 180], when the truth's pose is known.
  std::optional<double> heading_error_deg;
  double precision = 0, recall = 0;       // the fit's own means over its views
};

// `fitted` is the fitted body's mesh (or null: no vertex error); `truth_vertices` the truth's
// body (or null).
FrameAccuracy CompareFrame(const FrameFitResult& fit, const TriMesh* fitted,
                           const FrameGroundTruth& truth, const Vertices* truth_vertices);

struct SequenceAccuracy {
  int frames = 0;
  std::optional<double> mpjpe_mm, vertex_error_mm, height_error_mm;  // means where known
  std::optional<double> heading_error_deg;                           // mean where known
  int flips = 0;  // frames whose heading is off by more than 90° (a body fitted from its back)
  double precision = 0, recall = 0;                                  // means over the frames
  // Per joint, the mean error over the frames that compared it, in the order first seen.
  std::vector<std::pair<std::string, double>> joint_error_mm;
};
SequenceAccuracy Summarize(const std::vector<FrameAccuracy>& frames);

// {frames, precision, recall} and those of mpjpe_mm, vertex_error_mm, height_error_mm and
// joint_error_mm (an object: joint name → mm) that are known: the "accuracy" object of scape fit's
// and scape-client's summary.json and of scape evaluate's output.
nlohmann::json AccuracyToJson(const SequenceAccuracy& accuracy);

// {frame, precision, recall} and the frame's known errors, as AccuracyToJson names them: an entry
// of scape evaluate's per_frame list.
nlohmann::json FrameAccuracyToJson(const FrameAccuracy& accuracy);

}  // namespace scape
