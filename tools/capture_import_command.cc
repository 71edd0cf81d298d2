// `scape capture import --projections P.txt --masks 'dir/WD2_{camera}_00020_segmented.png'
// --width W --height H [--unit-scale s] [--up x,y,z] [--center] [--scale f] [--frame F] --out DIR`:
// a capture folder (core/capture/capture.h) from a projection-matrix calibration and a mask per
// camera (e.g. the thu-wd real capture).
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "core/camera/rig_io.h"
#include "core/capture/capture.h"
#include "core/silhouette/silhouette.h"
#include "core/util/status_macros.h"
#include "tools/command.h"
#include "tools/fitting.h"

namespace scape::tools {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

struct ImportArgs {
  std::string projections, masks, out;
  int width = 0, height = 0, frame = 0;
  double unit_scale = 1.0, scale = 1.0;
  std::vector<double> up;
  bool center = false;
};

absl::StatusOr<json> RunImport(const ImportArgs& a) {
  ProjectionRigOptions o;
  o.unit_scale = a.unit_scale;
  o.width = a.width;
  o.height = a.height;
  o.center_horizontally = a.center;
  if (!a.up.empty()) {
    if (a.up.size() != 3) return absl::InvalidArgumentError("--up: expected x,y,z");
    o.up = Eigen::Vector3d(a.up[0], a.up[1], a.up[2]);
  }
  if (!(a.scale > 0 && a.scale <= 1))
    return absl::InvalidArgumentError("--scale: expected a factor in (0, 1]");
  if (a.masks.find("{camera}") == std::string::npos)
    return absl::InvalidArgumentError("--masks: the pattern needs {camera} where the name goes");
  SCAPE_ASSIGN_OR_RETURN(CameraRig full, ReadProjectionRig(a.projections, o));
  CameraRig rig = full;
  for (Camera& c : rig.cameras) c = c.Scaled(a.scale);
  std::vector<cv::Mat> masks;
  int found = 0;
  for (const Camera& c : full.cameras) {
    const std::string path = absl::StrReplaceAll(a.masks, {{"{camera}", c.name}});
    if (!fs::exists(path)) {
      masks.emplace_back();
      continue;
    }
    SCAPE_ASSIGN_OR_RETURN(cv::Mat m, LoadSilhouette(path, c));
    if (a.scale < 1) {
      cv::Mat small;
      const Camera& s = rig.cameras[masks.size()];
      cv::resize(m, small, cv::Size(s.width, s.height), 0, 0, cv::INTER_AREA);
      m = small > 127;
    }
    masks.push_back(m);
    ++found;
  }
  if (found == 0) return absl::NotFoundError(absl::StrCat("--masks: no file matches ", a.masks));
  SCAPE_RETURN_IF_ERROR(WriteCaptureRig(a.out, rig));
  SCAPE_RETURN_IF_ERROR(WriteCaptureFrame(a.out, rig, a.frame, masks));
  return json{{"capture", a.out},
              {"cameras", rig.NumCameras()},
              {"masks", found},
              {"width", rig.cameras[0].width},
              {"height", rig.cameras[0].height}};
}

}  // namespace

Command AddCaptureImportCommand(CLI::App& app) {
  auto a = std::make_shared<ImportArgs>();
  CLI::App* capture = app.add_subcommand("capture", "capture folders");
  capture->require_subcommand(1);
  CLI::App* imp = capture->add_subcommand(
      "import", "a capture folder from a projection-matrix calibration and one mask per camera");
  imp->add_option("--projections", a->projections, "calibration text (K, dist, [R|t] blocks)")
      ->required();
  imp->add_option("--masks", a->masks, "mask path pattern with {camera}")->required();
  imp->add_option("--width", a->width, "image width, pixels")->required();
  imp->add_option("--height", a->height, "image height, pixels")->required();
  imp->add_option("--unit-scale", a->unit_scale, "metres per file unit")->capture_default_str();
  imp->add_option("--up", a->up, "world up in file coordinates x,y,z")->delimiter(',');
  imp->add_flag("--center", a->center, "centre the cameras horizontally on the origin");
  imp->add_option("--scale", a->scale, "image scale factor in (0, 1]")->capture_default_str();
  imp->add_option("--frame", a->frame, "frame number")->capture_default_str();
  imp->add_option("--out", a->out, "capture folder to write")->required();
  Command c;
  c.app = imp;
  c.run = [a] { return PrintJsonOrFailFitting(RunImport(*a)); };
  return c;
}

}  // namespace scape::tools
