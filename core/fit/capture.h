#pragma once

// Synthetic and recorded silhouette captures on disk, silhouette noise, and the motions and
// placement `scape synth` renders bodies with (issue 4; seed: scape-shape-and-pose-from-images §5,
// whose experiments fit to silhouettes of known bodies, and Fig. 5 for overlays).
//
// A capture is a folder (the format `scape fit` reads):
//   rig.json                           the rig (WriteRigJson / ReadRigJson, core/fit/camera_io.h)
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
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/body/body_params.h"
#include "core/body/skeleton.h"
#include "core/fit/camera.h"
#include "core/geometry/mesh.h"

namespace scape {

// Degradations of a clean rendered silhouette, imitating real segmentation. Applied per view in
// the order: dilation, erosion, boundary jitter, missing regions, spurious blobs.
struct SilhouetteNoise {
  int dilate_px = 0;  // dilation by a disk of this radius (loose clothing, hair), pixels, >= 0
  int erode_px = 0;   // erosion by a disk of this radius (under-segmentation), pixels, >= 0
  // Boundary jitter: the mask is warped by a smooth random displacement field (each component
  // uniform in [−1, 1] on a grid of spacing jitter_scale_px, bicubically interpolated, scaled to
  // this amplitude), so the boundary wobbles while the area stays nearly the same. Pixels, >= 0.
  double boundary_jitter_px = 0;
  double jitter_scale_px = 12;  // correlation length of the jitter field, pixels, > 0
  // Spurious blobs: filled disks placed in the background away from the silhouette when there is
  // room (new connected components), radius uniform in [min, max] pixels.
  int spurious_blobs = 0;  // >= 0
  double blob_radius_min_px = 2;
  double blob_radius_max_px = 6;
  // Missing regions: disks erased inside the silhouette, centred where the silhouette is at least
  // the radius thick when there is such a place (holes), radius uniform in [min, max] pixels.
  int missing_regions = 0;  // >= 0
  double missing_radius_min_px = 2;
  double missing_radius_max_px = 5;
  // Views dropped per frame: each camera independently with this probability, in [0, 1), but never
  // all of them; plus the named cameras in every frame.
  double drop_view_probability = 0;
  std::vector<std::string> dropped_views;

  // Checks the fields; the message names the bad one.
  absl::Status Validate() const;
};

// The noisy version of `mask` (CV_8UC1, 255 = foreground, any size); the input is unchanged.
// Deterministic for the generator's state. InvalidArgument for a bad mask or bad options.
absl::StatusOr<cv::Mat> ApplyNoise(const cv::Mat& mask, const SilhouetteNoise& noise,
                                   std::mt19937_64& rng);

// The cameras to drop in one frame: noise.dropped_views (each must name a camera of the rig) plus
// each other camera with noise.drop_view_probability, keeping at least one camera unless the named
// ones are all of them. Names in the rig's order.
absl::StatusOr<std::vector<std::string>> ChooseDroppedViews(const CameraRig& rig,
                                                            const SilhouetteNoise& noise,
                                                            std::mt19937_64& rng);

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

// Motions in a skeleton's DOFs for synthetic sequences.
enum class MotionKind {
  kWalk,    // walking in place, a gait cycle every kWalkCycleFrames (needs the human skeleton)
  kRandom,  // smooth random motion: key poses within 60% of the joint limits every
            // kRandomKeyFrames frames, eased between (zero velocity at the keys), slow turning
};
inline constexpr int kWalkCycleFrames = 24;
inline constexpr int kRandomKeyFrames = 12;

// "walk" or "random"; InvalidArgument otherwise.
absl::StatusOr<MotionKind> ParseMotionKind(const std::string& name);

// `frames` (>= 1) consecutive poses: body_pose within the limits, global_orient a heading about +Z
// (random for the sequence, slowly turning for kRandom), transl 0, betas empty. kWalk needs the
// joints of HumanJoints (l_thigh, l_shin, l_foot, l_upper_arm, l_forearm and r_…, chest).
absl::StatusOr<std::vector<BodyParams>> SampleMotion(const Skeleton& skeleton, MotionKind kind,
                                                     int frames, std::mt19937_64& rng);

// The point of the floor the rig looks at: the least-squares intersection of the optical axes,
// projected on z = 0 (world). For a ring, its centre. Parallel axes (a single camera): the point 3
// m ahead along the mean axis, projected.
Eigen::Vector3d CaptureVolumeCentre(const CameraRig& rig);

// The translation that stands a body on the floor at `centre`: moves the vertices' centroid
// horizontally onto centre's (x, y) and the lowest vertex to z = centre.z().
Eigen::Vector3d StandingOffset(const Vertices& vertices, const Eigen::Vector3d& centre);

}  // namespace scape
