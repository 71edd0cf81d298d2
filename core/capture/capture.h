#pragma once

// Synthetic and recorded silhouette captures on disk: the rig, the masks and, for synthetic ones,
// the ground truth (seed: scape-shape-and-pose-from-images §5, whose experiments fit to silhouettes
// of known bodies).
//
// A capture is a folder (the format `scape fit` reads):
//   rig.json                           the rig (WriteRigJson / ReadRigJson, core/camera/rig_io.h)
//   frames/<frame:06d>/<camera>.png    8-bit single-channel masks, 255 = foreground, the camera's
//                                      calibrated size; a missing file is a dropped view
//   ground_truth.json                  optional, synthetic captures only:
//     {"format": "scape-capture-ground-truth", "format_version": 1, "source": "...",
//      "template_vertices": N, "noise": {SilhouetteNoise fields}, "noise_seed": S,
//      "frames": [{"frame": i, "subject": "...",
//                  "params": {"betas": [...], "body_pose": [...], "global_orient": [3],
//                             "transl": [3]}                      (when known; betas when known)
//                  "joints": {"pelvis": [x, y, z], ...}           (world, metres, when known)
//                  "vertices_file": "gt/<frame:06d>.ply"         (template's correspondence)
//                  "height_m": 1.74                               (the subject's stature, when known)
//                  "dropped_views": ["cam02"], "noise_seed": s}]}
//   gt/<frame:06d>.ply                 the body (world frame, metres) with the template's faces
//   overlays/<frame:06d>/<camera>.png  optional: the clean body over the noisy masks (BGR)
// Frame numbers are the folder names; they need not start at 0 or be contiguous.

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/body/body_params.h"
#include "core/body/skeleton.h"
#include "core/camera/camera.h"
#include "core/synth/noise.h"

namespace scape {

// Ground truth of one frame of a synthetic capture.
struct FrameGroundTruth {
  int frame = 0;
  std::string subject;               // the body's subject name ("" when unknown)
  std::optional<BodyParams> params;  // when known; betas empty when the body is not the model's
  bool betas_known = true;           // false: params.betas are not meaningful (not written)
  std::vector<std::pair<std::string, Eigen::Vector3d>> joints;  // world, metres; may be empty
  std::string vertices_file;                                    // relative to the folder, or ""
  std::optional<double> height_m;  // the subject's stature (rest pose, soles to crown), when known
  std::vector<std::string> dropped_views;
  uint64_t noise_seed = 0;  // seed of this frame's noise generator
};

struct CaptureGroundTruth {
  std::string source;         // what made the bodies, free text
  int template_vertices = 0;  // vertex count of the correspondence the vertex files are in
  SilhouetteNoise noise;
  uint64_t noise_seed = 0;
  std::vector<FrameGroundTruth> frames;
};

// ground_truth.json in the layout above; errors name the file and the JSON path.
absl::Status WriteGroundTruth(const std::string& path, const CaptureGroundTruth& truth);
absl::StatusOr<CaptureGroundTruth> ReadGroundTruth(const std::string& path);

// "<folder>/frames/<frame:06d>/<camera>.png".
std::string CaptureMaskPath(const std::string& folder, int frame, const std::string& camera);

// Writes <folder>/rig.json (validated first), creating the folder.
absl::Status WriteCaptureRig(const std::string& folder, const CameraRig& rig);

// Writes one frame's masks: masks[i] (CV_8UC1 of camera i's size) to CaptureMaskPath; an empty
// Mat is a dropped view (no file, and a stale one is removed). #masks == #cameras.
absl::Status WriteCaptureFrame(const std::string& folder, const CameraRig& rig, int frame,
                               const std::vector<cv::Mat>& masks);

// One frame of a capture read from disk.
struct CaptureFrame {
  int frame = 0;
  std::vector<std::string> mask_paths;     // #cameras; "" for a dropped view
  std::vector<std::string> dropped_views;  // names of the cameras without a file
  std::vector<cv::Mat> masks;              // #cameras when loaded (empty Mat = dropped), else {}
};

struct Capture {
  std::string folder;
  CameraRig rig;
  std::vector<CaptureFrame> frames;                // ascending frame numbers
  std::optional<CaptureGroundTruth> ground_truth;  // when ground_truth.json exists
};

// Reads a capture folder: the rig, every frame folder (names of 6 digits) and, optionally, the
// ground truth. Every mask is read with LoadSilhouette, so a size other than the camera's is an
// error naming the file and the camera; a PNG that names no camera of the rig is an error too.
// Masks are kept when `load_masks` is set.
absl::StatusOr<Capture> ReadCapture(const std::string& folder, bool load_masks = false);

}  // namespace scape
