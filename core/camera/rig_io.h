#pragma once

// Reading and writing camera rigs (conventions of DESIGN.md, "Conventions"): the OpenCV FileStorage
// pair intri.yml / extri.yml, the project's JSON form, and text files of per-camera K + [R|t]
// blocks or 3×4 projection matrices. Every reader returns a rig that passed CameraRig::Validate();
// errors name the file, the camera and the field.

#include <optional>
#include <string>

#include <Eigen/Core>
#include <opencv2/core/types.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/camera/rig_transforms.h"

namespace scape {

// Reads the OpenCV FileStorage (YAML, XML or JSON) pair written by the common multi-view capture
// tools. intri.yml: `names` (sequence of strings), `K_<name>` 3×3, `dist_<name>` with 4 or 5
// values (k1 k2 p1 p2 [k3]; 1×n or n×1), optional `H_<name>` / `W_<name>` (image height / width,
// pixels). extri.yml: `R_<name>` (Rodrigues vector, 3 values) and/or `Rot_<name>` (3×3),
// `T_<name>` (3 values, metres), both cam_from_world; optional `up` (3 values, the project's
// extension; default +Z). When both R_ and Rot_ are given they must agree to 1e-5 rad, and Rot_ is
// used. A rotation within 1e-4 of orthonormal is snapped to the nearest rotation. Matrices may also
// be plain sequences of numbers. CRLF line ends and a UTF-8 byte-order mark are tolerated; a file
// without a `%YAML` header is read as YAML. A camera without H_/W_ gets `default_size`; without
// either, it is an error naming the camera and the key.
absl::StatusOr<CameraRig> ReadOpenCvRig(const std::string& intri_yml, const std::string& extri_yml,
                                        std::optional<cv::Size> default_size = {});

// Writes `rig` (validated first) as intri.yml / extri.yml in the layout ReadOpenCvRig reads: all of
// names, K_, dist_ (1×5), H_, W_ and names, R_, Rot_, T_, up. Doubles are written with 17
// significant digits, so a round trip reproduces the rig to ~1e-15. Camera names must consist of
// [A-Za-z0-9_-] (FileStorage key characters).
absl::Status WriteOpenCvRig(const CameraRig& rig, const std::string& intri_yml,
                            const std::string& extri_yml);

// The project's JSON form of a rig:
//   {"up": [0, 0, 1], "cameras": [{"name": "cam00", "width": 640, "height": 480,
//     "K": [9, row-major], "dist": [k1 k2 p1 p2 k3] (4 or 5 values), "R": [9, row-major,
//     cam_from_world], "t": [3, metres]}]}
// "up" is optional (default +Z). Errors name the JSON path ("cameras[2].K: ..."). Numbers are
// written in shortest round-trip form, so a round trip is exact.
std::string RigToJsonString(const CameraRig& rig);
absl::StatusOr<CameraRig> RigFromJsonString(const std::string& json);
// RigToJsonString / RigFromJsonString through a file; errors name `path`. The writer validates.
absl::Status WriteRigJson(const CameraRig& rig, const std::string& path);
absl::StatusOr<CameraRig> ReadRigJson(const std::string& path);

// How ReadProjectionRig turns a text file's frame and units into the rig's world frame.
struct ProjectionRigOptions {
  // Metres per file unit (0.1 for a file in decimetres); > 0.
  double unit_scale = 1.0;
  // The world's up direction in file coordinates (any length > 0). When set, the rig is rotated by
  // the smallest rotation that takes it to +Z; unset, the file's axes are kept and up is +Z.
  std::optional<Eigen::Vector3d> up;
  // After scaling and rotating, translate horizontally (x, y) so that the cameras' centroid lies on
  // the world's vertical axis (x = y = 0); the vertical coordinate is kept (z = 0 stays at the file
  // origin's height).
  bool center_horizontally = false;
  // Image size of every camera, pixels; > 0 (the text formats carry none).
  int width = 0;
  int height = 0;

  // Checks the fields; the message names the bad one.
  absl::Status Validate() const;
};

// Reads a text file of camera blocks. A camera is either a block or one line. Each block starts
// with a header line holding the camera's name (any line that is not a row of two or more numbers,
// e.g. "0" or "cam07"; the name is the trimmed line), followed by whitespace-separated numbers;
// blank lines and lines starting with '#' are skipped. The block's layout is told by its count of
// numbers:
//   12:          a 3×4 projection matrix P = λ K [R|t] (row-major, any scale λ ≠ 0), decomposed
//   with
//                cv::decomposeProjectionMatrix into K (K(2,2) = 1, fx, fy > 0), a proper R and t;
//   21 + n:      K (3×3 row-major), n ∈ {0, 2, 4, 5} distortion coefficients (k1 k2 [p1 p2 [k3]]),
//                then the 3×4 extrinsics [R|t] (row-major, cam_from_file, X_cam = R·X + t) — the
//                format of thu-wd's calibParamsI.txt (n = 2).
// A one-line camera is its name followed by 12 or more numbers on the same line:
//   12:          P as above;
//   21:          K (3×3), R (3×3), t (3), each row-major (cam_from_file).
// Rotations within 1e-4 of orthonormal are snapped to the nearest rotation. The file frame is then
// mapped to the world by `options` (scale, up → +Z, centring); `world_from_file` (optional)
// receives that similarity, for mapping file-frame points.
absl::StatusOr<CameraRig> ReadProjectionRig(const std::string& path,
                                            const ProjectionRigOptions& options,
                                            Similarity3* world_from_file = nullptr);

// The cameras of such a text file in its own frame and units, in file order, with their image size
// unset (0 × 0) and not validated: for callers that take the sizes and the world frame from
// elsewhere (core/capture/capture_import.h). Errors name the file, the line and the camera.
absl::StatusOr<std::vector<Camera>> ReadProjectionCameras(const std::string& path);

// Reads Pose2Sim's Calib.toml: one table per camera (`[cam_01]`, any name but `metadata`) with
// `name` (default: the table's name), `size` [width, height] (pixels), `matrix` K (3×3, nested
// rows), `distortions` (k1 k2 p1 p2 [k3]), `rotation` (Rodrigues vector, cam_from_world),
// `translation` (metres, cam_from_world) and `fisheye` (must be false). The world is the file's
// (up +Z). Errors name the file and the table; a TOML syntax error names the line and column.
absl::StatusOr<CameraRig> ReadPose2SimRig(const std::string& path);

}  // namespace scape
