#pragma once

// The output folder of a sequence's fit, written the same way by `scape fit` and scape-client:
//   frames.jsonl                       one FrameFitToJson line per fitted frame (core/capture/
//                                      fit_json.h)
//   meshes/<frame:06d>.<ply|obj>       the fitted mesh (world frame, metres)
//   overlays/<frame:06d>/<camera>.png  the fitted silhouette over the observed one (BGR, as
//                                      SilhouetteOverlay draws it)
//   motion.bvh                         the motion on the sequence's skeleton (WriteBvh)
//   motion.glb                         the fitted meshes as an animated glTF 2.0 binary
//                                      (gltf_export.h), one keyframe per frame
//   measurements.csv                   one row per frame: frame, timestamp_s, then each
//                                      measurement (metres, m³) in the frames' order of names
//   summary.json                       FitSummaryJson of the frames, with the caller's keys
//   report.html                        optional: the page of fit_report.h

#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <opencv2/core/mat.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/body/body_params.h"
#include "core/body/skeleton.h"
#include "core/capture/accuracy.h"
#include "core/fit/sequence_fitter.h"
#include "core/geometry/mesh.h"
#include "core/measure/sequence_shape.h"

namespace scape {

// The summary of a sequence's fitted frames (`frames` in order, `accuracy` those that have ground
// truth): frames, seconds_per_frame, evaluations_per_frame, tracked_frames,
// seconds_per_tracked_frame, evaluations_per_tracked_frame (the tracked frames alone: tracking
// speed without the cold first frame), cold_frames, seconds_per_cold_frame,
// evaluations_per_cold_frame (the others: fitted from the silhouettes alone), precision and recall (means over the frames), measurements
// (the last frame's {name: value}, when there is a frame) and accuracy (AccuracyToJson, when
// there is ground truth).
nlohmann::json FitSummaryJson(const std::vector<FrameFitResult>& frames,
                              const std::vector<FrameAccuracy>& accuracy);

// A sequence's posture-invariant shape (core/measure/sequence_shape.h) as JSON: frames,
// measurements and spread ({name: value}, metres and m³, the spread a standard deviation over the
// frames; empty when the skeleton is not human), variation_mm and variation_sd_mm.
nlohmann::json SequenceShapeJson(const SequenceShape& shape);

// What a FitOutputWriter writes.
struct FitOutputOptions {
  std::string folder;  // the output folder, created; "" = write nothing (the summary only)
  bool meshes = true;  // meshes/<frame:06d>.<mesh_format> of the frames given a mesh
  std::string mesh_format = "ply";  // "ply" or "obj"
  bool overlays = false;            // overlays/<frame:06d>/<camera>.png
  bool bvh = true;                  // motion.bvh, when Finish is given the skeleton
  double fps = 30;                  // frames per second of the BVH, > 0
  bool summary = true;              // summary.json
  bool gltf = true;                 // motion.glb, when frames were given meshes
  bool csv = true;                  // measurements.csv
  bool report = false;              // report.html (with overlays, its contact sheet)
  // Frames may fail (AddFailure): the summary counts them as failed_frames.
  bool count_failures = false;
};

// One view's overlay of a fitted frame: both masks CV_8UC1 of the camera's size, 255 = inside.
struct FitOverlay {
  std::string camera;
  cv::Mat fitted;    // the fitted body's silhouette
  cv::Mat observed;  // the frame's silhouette
};

// Writes a fit's output folder frame by frame, then the BVH and the summary. Not thread-safe.
class FitOutputWriter {
 public:
  // Validates the options (InvalidArgument naming the field) and creates the folder (and
  // meshes/) and frames.jsonl (Internal naming the path when it cannot).
  static absl::StatusOr<std::unique_ptr<FitOutputWriter>> Create(const FitOutputOptions& options);

  // One fitted frame, in sequence order: its line, its mesh (when `mesh` is not null and meshes
  // are written), its overlays (when they are written) and its accuracy (for the summary).
  absl::Status Add(const FrameFitResult& fit, const TriMesh* mesh,
                   const std::vector<FitOverlay>& overlays,
                   const std::optional<FrameAccuracy>& accuracy);
  // A frame that could not be fitted (written nowhere; counted with count_failures).
  void AddFailure() { ++failed_; }

  // Flushes frames.jsonl, writes motion.bvh (when bvh is set, `skeleton` is not null and a frame
  // was added: the frames' bodies on the skeleton with joints `rest_joints` (#joints × 3, world,
  // metres, the sequence's shape in the rest pose)), motion.glb (when gltf is set and every frame
  // had a mesh; keyframes at (frame − first frame) / fps seconds), measurements.csv,
  // summary.json (when summary is set) and report.html (when report is set).
  // Returns the summary: FitSummaryJson (and failed_frames with count_failures) with `extra`'s
  // keys added.
  absl::StatusOr<nlohmann::json> Finish(
      const Skeleton* skeleton,
      const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& rest_joints,
      const nlohmann::json& extra = nlohmann::json::object());

  const std::vector<FrameFitResult>& frames() const { return frames_; }
  const std::vector<FrameAccuracy>& accuracy() const { return accuracy_; }
  int failed() const { return failed_; }

 private:
  FitOutputWriter() = default;
  std::string Path(const std::string& name) const;
  absl::Status WriteMeasurementsCsv() const;

  FitOutputOptions options_;
  std::ofstream jsonl_;
  std::vector<FrameFitResult> frames_;
  std::vector<FrameAccuracy> accuracy_;
  Faces faces_;                     // of the frames' meshes (gltf)
  std::vector<Vertices> vertices_;  // each frame's mesh, while every frame has one (gltf)
  bool all_meshes_ = true;
  int failed_ = 0;
};

}  // namespace scape
