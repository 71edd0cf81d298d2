// `scape capture import`: a capture folder (core/capture/capture.h) from a recorded sequence in the
// layouts of the common multi-view tools (core/capture/capture_import.h):
//   scape capture import --calibration calib.txt|Calib.toml|rig.json|intri.yml [--extri extri.yml]
//                        | --easymocap DIR
//                        --masks PATTERN | --images PATTERN --backgrounds PATTERN
//                        | --videos PATTERN --backgrounds PATTERN
//                        [--first F] [--last L] [--step S] [--frame N] [--width W --height H]
//                        [--mask-threshold T] [--invert-masks] [--allow-missing]
//                        [--unit-scale s] [--up x,y,z] [--origin file|floor|cameras] [--center]
//                        [--scale f] [--overwrite] --out DIR
// Patterns hold {camera} and, for sequences, {frame} or {frame:06d}. Prints the import's summary.
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/capture/capture_import.h"
#include "tools/command.h"
#include "tools/fitting.h"

namespace scape::tools {
namespace {

struct ImportArgs {
  CaptureImportOptions options;
  std::vector<double> up;
  double unit_scale = 0;
  std::string origin;
  bool center = false;
};

absl::StatusOr<nlohmann::json> RunImport(ImportArgs a) {
  CaptureImportOptions& o = a.options;
  if (!a.up.empty()) {
    if (a.up.size() != 3) return absl::InvalidArgumentError("--up: expected x,y,z");
    o.up = Eigen::Vector3d(a.up[0], a.up[1], a.up[2]);
  }
  if (a.unit_scale != 0) o.unit_scale = a.unit_scale;
  if (a.center && !a.origin.empty() && a.origin != "cameras")
    return absl::InvalidArgumentError("--center is --origin cameras: give one of them");
  if (a.center) a.origin = "cameras";
  if (a.origin == "file") {
    o.origin = CaptureImportOptions::Origin::kFile;
  } else if (a.origin == "floor") {
    o.origin = CaptureImportOptions::Origin::kFloor;
  } else if (a.origin == "cameras") {
    o.origin = CaptureImportOptions::Origin::kCameras;
  } else if (!a.origin.empty()) {
    return absl::InvalidArgumentError("--origin: expected file, floor or cameras");
  }
  return ImportCapture(o);
}

}  // namespace

Command AddCaptureImportCommand(CLI::App& app) {
  auto a = std::make_shared<ImportArgs>();
  CaptureImportOptions& o = a->options;
  CLI::App* capture = app.add_subcommand("capture", "capture folders");
  capture->require_subcommand(1);
  CLI::App* imp = capture->add_subcommand(
      "import",
      "a capture folder from a recorded sequence: a calibration and masks, or colour pictures or "
      "videos with background plates");
  imp->add_option("--calibration,--projections", o.calibration,
                  "text (P, K+[R|t] or one-line K R t per camera), Pose2Sim Calib.toml, rig.json, "
                  "or OpenCV intri.yml with --extri");
  imp->add_option("--extri", o.extri, "OpenCV extri.yml (with an intri.yml calibration)");
  imp->add_option("--easymocap", o.easymocap,
                  "EasyMocap folder: intri.yml, extri.yml, mask/<camera>/ or images/<camera>/ "
                  "with background/<camera>.<ext>");
  imp->add_option("--masks", o.masks,
                  "mask pattern with {camera} and {frame} or {frame:06d} (PNG, PBM/PGM, JPG; "
                  "foreground brighter than --mask-threshold)");
  imp->add_option("--images", o.images, "colour picture pattern (with --backgrounds)");
  imp->add_option("--videos", o.videos, "one video per camera, pattern with {camera}");
  imp->add_option("--backgrounds", o.backgrounds, "background plate pattern with {camera}");
  imp->add_option("--first", o.first, "first frame number kept (default: the first found)");
  imp->add_option("--last", o.last, "last frame number kept (default: the last found)");
  imp->add_option("--step", o.step, "keep every step-th frame from the first")
      ->capture_default_str();
  imp->add_option("--frame", o.frame, "frame number of a pattern without {frame}")
      ->capture_default_str();
  imp->add_option("--width", o.width, "image width, pixels (default: each camera's first picture)");
  imp->add_option("--height", o.height, "image height, pixels");
  imp->add_option("--mask-threshold", o.threshold, "masks: foreground is grey > T (0..254)")
      ->capture_default_str();
  imp->add_flag("--invert-masks", o.invert, "masks: foreground is dark (grey <= T)");
  imp->add_option("--background-threshold", o.background.threshold,
                  "background subtraction: colour distance of the foreground")
      ->capture_default_str();
  imp->add_flag("--allow-missing", o.allow_missing,
                "a missing picture becomes a dropped view instead of an error");
  imp->add_option("--unit-scale", a->unit_scale,
                  "metres per file unit (default: the calibration's, else from the visual hull)");
  imp->add_option("--up", a->up,
                  "world up in file coordinates x,y,z (default: the calibration's, else from the "
                  "cameras)")
      ->delimiter(',');
  imp->add_option("--origin", a->origin,
                  "file, floor (under the first frame's subject) or cameras (their centroid); "
                  "default: the calibration's, floor for text calibrations");
  imp->add_flag("--center", a->center, "same as --origin cameras");
  imp->add_option("--scale", o.scale, "image scale factor in (0, 1]")->capture_default_str();
  imp->add_flag("--overwrite", o.overwrite, "replace an existing capture folder");
  imp->add_option("--out", o.out, "capture folder to write")->required();
  Command c;
  c.app = imp;
  c.run = [a] { return PrintJsonOrFailFitting(RunImport(*a)); };
  return c;
}

}  // namespace scape::tools
