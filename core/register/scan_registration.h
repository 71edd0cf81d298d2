#pragma once
// A real scan brought into a SCAPE model's template correspondence (seed:
// kinematic-consensus-correspondence §3.1 and §3.3): the scan read in any unit and with any up
// axis; the model fitted to it in 3D (pose, shape and translation by iterated closest points, from
// the rest, relaxed and halfway postures at several headings, the best few refined, chosen by how
// well body and scan cover each other) to place the markers; then the fitted body deformed onto the
// scan by the non-rigid registration (nonrigid_registration.h), with the markers given by a
// landmark file or, without one, the fitted body's landmark vertices pulled onto the scan.
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/body/synthesizer.h"
#include "core/register/nonrigid_registration.h"
#include "core/register/surface_index.h"

namespace scape {

// `count` vertices of `v` (#V by 3) spread over it: farthest-point sampling from vertex 0 (at most
// #V; none for count <= 0). The automatic markers, and the benchmark's.
std::vector<int> SpreadVertices(const Vertices& v, int count);

// How to read a scan file into the model's frame (metres, +Z up).
struct ScanReadOptions {
  // Metres per file unit; 0 takes metres and refuses a scan whose extent along `up` is not a
  // body's (0.3–2.6 m), e.g. millimetres given without a unit.
  double unit_m = 0;
  std::string up = "z";  // the file's up axis: x, y, z, -x, -y or -z
};

// Rotation taking the file's axes into the model's (`up` onto +Z, a right-handed frame); errors
// name a bad axis.
absl::StatusOr<Eigen::Matrix3d> ScanRotation(const std::string& up);

// Reads a PLY or OBJ scan with faces (a point cloud without faces has no normals to match by: an
// error says so), scales and rotates it into the model's frame and checks it: finite coordinates,
// a plausible body extent. Errors name the file.
absl::StatusOr<TargetSurface> ReadScan(const std::string& path, const ScanReadOptions& options);

// A landmark file (JSON): {"landmarks": [{"source_vertex": i, "target_point": [x, y, z]} or
// {"source_vertex": i, "target_vertex": j}, ...]}; source vertices index the model's template,
// target points are in the scan file's coordinates and unit, target vertices index the scan's
// vertices. Returned in the model's frame (`rotation`·unit·p). Errors name the file, the entry and
// the field (an index out of range, a non-finite point).
absl::StatusOr<std::vector<RegistrationMarker>> ReadLandmarks(const std::string& path,
                                                              int source_vertices,
                                                              const TargetSurface& scan,
                                                              const Eigen::Matrix3d& rotation,
                                                              double unit_m);

struct ScanRegistrationOptions {
  int betas = 6;          // shape coefficients of the model fit, >= 0
  int headings = 12;      // headings tried about +Z per start posture (evenly spaced), >= 1
  int rounds = 4;         // closest-point rounds of the model fit after the heading is chosen, >= 1
  int lm_iterations = 4;  // Levenberg–Marquardt iterations per round, >= 1
  int markers = 32;       // automatic markers (farthest-point sample of the template), >= 0
  int threads = 2;
  NonrigidOptions nonrigid;
  absl::Status Validate() const;
};

struct ScanRegistrationResult {
  BodyParams params;   // the model fit
  Vertices model_fit;  // its body, #V by 3
  double model_fit_rms_m = 0;
  double heading_rad = 0;                   // the heading the fit started from
  std::vector<RegistrationMarker> markers;  // those the registration used
  NonrigidResult registration;              // the scan in the template's correspondence
};

// Registers `synthesizer`'s model to `scan`. `landmarks`, when not empty, are the markers of the
// non-rigid stage (the model fit does not use them yet); otherwise options.markers automatic
// ones. Errors (InvalidArgument): bad options or landmarks; an empty overlap (under 5 % of the
// fitted model's vertices find a compatible scan point within the outlier threshold).
absl::StatusOr<ScanRegistrationResult> RegisterScan(
    const Synthesizer& synthesizer, const SurfaceIndex& scan,
    const std::vector<RegistrationMarker>& landmarks, const ScanRegistrationOptions& options);

}  // namespace scape
