#pragma once

// Whole recorded sequences into a capture folder (capture.h), from the layouts of the common
// multi-view tools:
//   calibrations  a text file of camera blocks or one-line cameras (ReadProjectionCameras: 3×4 P,
//                 K + [R|t], or K R t), OpenCV intri.yml / extri.yml (EasyMocap), Pose2Sim's
//                 Calib.toml, or the project's rig.json;
//   silhouettes   masks (PNG, PBM/PGM, JPG or anything OpenCV decodes; grey = the mean of the
//                 channels; foreground = brighter than the threshold, or darker when inverted),
//                 colour image sequences, or one video per camera (OpenCV's video reader), the
//                 latter two against a background plate per camera (SubtractBackground).
// Paths are patterns: `{camera}` is the camera's name, `{frame}` a frame number of any digits and
// `{frame:06d}` one of exactly 6 (zero-padded); either may sit in folder names too. Frames keep the
// source's numbers. A single picture per camera (no `{frame}`) is frame `frame`; a video's pictures
// are frames 0, 1, 2, ...
//
// The world frame: the up direction, the unit and the origin are taken from the calibration where
// it states them (OpenCV `up`, Pose2Sim and rig.json: +Z up, metres, the file's origin) and found
// from the data where it does not (a text calibration; an OpenCV pair without `up`): the up
// direction from the cameras (EstimateUp), the unit as the power of ten (m, dm, cm, mm) that makes
// the visual hull of the first frame a person's height, and the origin on the floor under that hull
// (its lowest point at z = 0, its centre at x = y = 0). Flags override each.
//
// Every camera and frame is checked: a camera of the calibration without pictures, a missing
// picture (an error unless missing ones may be dropped views), a picture of the wrong size, a
// picture naming no camera. Errors name the camera, the frame and the file. The folder is written
// under a temporary name and renamed when complete, so a failed import leaves nothing that looks
// like a capture.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/silhouette/silhouette.h"

namespace scape {

struct CaptureImportOptions {
  // The calibration: `calibration` (with `extri` for an OpenCV intri.yml), or an EasyMocap folder
  // `easymocap` holding intri.yml and extri.yml (and, unless a pattern is given, mask/<camera>/ or
  // images/<camera>/ with background/<camera>.<ext>).
  std::string calibration;
  std::string extri;
  std::string easymocap;
  // The silhouettes: exactly one of the three patterns (EasyMocap's folder supplies one).
  std::string masks;
  std::string images;       // colour pictures, with `backgrounds`
  std::string videos;       // one video per camera (`{camera}`, no `{frame}`), with `backgrounds`
  std::string backgrounds;  // `{camera}`: each camera's background plate (8-bit, 1 or 3 channels)
  // Frames: a pattern without `{frame}` gives frame `frame`; otherwise the frames found, kept when
  // first ≤ f ≤ last (−1: unbounded) and (f − start) is a multiple of `step` (start: `first`, or
  // the smallest frame found).
  int frame = 0;
  int first = -1;
  int last = -1;
  int step = 1;
  // Each camera's image size, pixels, for calibrations that carry none; 0: the size of the
  // camera's first picture.
  int width = 0;
  int height = 0;
  int threshold = 127;  // a mask's foreground: grey > threshold (0..254)
  bool invert = false;  // foreground is dark: grey <= threshold
  BackgroundSubtractionOptions background;
  bool allow_missing = false;  // a missing picture is a dropped view, not an error
  double scale = 1.0;          // image scale factor of the capture, (0, 1]
  // The world frame (see above); unset: the calibration's where it states it, else found.
  std::optional<Eigen::Vector3d> up;  // in file coordinates, any length > 0
  std::optional<double> unit_scale;   // metres per file unit, > 0
  enum class Origin { kFile, kFloor, kCameras };
  // kFile: the file's; kFloor: on the floor under the first frame's visual hull; kCameras: the
  // cameras' horizontal centroid, the file origin's height.
  std::optional<Origin> origin;
  std::string out;         // the capture folder to write
  bool overwrite = false;  // replace an existing `out`
};

// Imports the sequence; returns the summary (JSON): capture, format, source, cameras, frames
// {count, first, last, step}, masks (written), dropped_views [{camera, frame}], width, height,
// world {up_in_file, up_method, up_snapped_to, unit_scale, unit_method, origin, subject_height_m,
// world_from_file {scale, rotation (9, row-major), translation}}. The summary is also written to
// <out>/import.json.
absl::StatusOr<nlohmann::json> ImportCapture(const CaptureImportOptions& options);

// The visual hull of one frame: centres (world frame of the rig) of the voxels of a grid of
// `resolution`³ over `box_min`..`box_max` that project inside the foreground of every view that
// sees them, seen by at least half of the views with a mask (at least 2). `masks` holds #cameras
// masks (CV_8UC1 of each camera's size; an empty Mat is a missing view). `voxel_size` (optional)
// receives the voxel's edge, metres or file units.
std::vector<Eigen::Vector3d> CarveVisualHull(const CameraRig& rig,
                                             const std::vector<cv::Mat>& masks,
                                             const Eigen::Vector3d& box_min,
                                             const Eigen::Vector3d& box_max, int resolution,
                                             double* voxel_size = nullptr);

}  // namespace scape
