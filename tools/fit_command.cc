// `scape fit`: fits a capture folder frame by frame (seed: scape-shape-and-pose-from-images §4
// and §6).
//
//   scape fit --model M.scape --capture DIR --out DIR [search options] [--overlays] [--report]
//   [--format ply|obj]
//     writes the output folder of core/capture/fit_output.h: DIR/frames.jsonl (one
//     FrameFitToJson line per frame), DIR/meshes/<frame>.<format>, DIR/motion.bvh,
//     DIR/motion.glb, DIR/measurements.csv, DIR/summary.json, DIR/overlays/<frame>/<camera>.png
//     with --overlays, DIR/report.html with --report; prints the summary
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/capture/capture.h"
#include "core/util/status_macros.h"
#include "proto/model_io.h"
#include "tools/command.h"
#include "tools/fitting.h"

namespace scape::tools {
namespace {

using nlohmann::json;

struct FitArgs {
  std::string model = "out/default.scape";
  std::string capture, out, format = "ply";
  bool overlays = false;
  bool report = false;
  SearchArgs search;
};

absl::StatusOr<json> RunFit(const FitArgs& a) {
  SCAPE_ASSIGN_OR_RETURN(ScapeModel m, LoadModel(a.model));
  auto model = std::make_shared<const ScapeModel>(std::move(m));
  SCAPE_ASSIGN_OR_RETURN(const Capture cap, ReadCapture(a.capture, /*load_masks=*/true));
  if (cap.frames.empty()) return absl::InvalidArgumentError(absl::StrCat(a.capture, ": no frames"));
  const json extra = {{"capture", a.capture}, {"model", a.model}, {"out", a.out}};
  SCAPE_ASSIGN_OR_RETURN(Fitted f,
                         FitCapture(model, cap, a.search, a.out, a.format, a.overlays || a.report,
                                    /*summary=*/true, extra, a.report));
  return std::move(f.summary);
}

}  // namespace

Command AddFitCommand(CLI::App& app) {
  auto a = std::make_shared<FitArgs>();
  CLI::App* fit = app.add_subcommand(
      "fit",
      "fit a capture folder: per frame JSON lines, meshes, overlays, and a BVH of the motion");
  fit->add_option("--model", a->model, "model file (.scape)")->capture_default_str();
  fit->add_option("--capture", a->capture, "capture folder (rig.json, frames/)")->required();
  fit->add_option("--out", a->out, "output folder")->required();
  fit->add_option("--format", a->format, "mesh format: ply or obj")->capture_default_str();
  fit->add_flag(
      "--overlays", a->overlays,
      "write overlays/<frame>/<camera>.png (yellow both, red image only, blue body only)");
  fit->add_flag("--report", a->report,
                "write report.html: figures, per-frame charts, measurements and the overlays' "
                "contact sheet (implies --overlays)");
  a->search.Add(fit);
  Command c;
  c.app = fit;
  c.run = [a] { return PrintJsonOrFailFitting(RunFit(*a)); };
  return c;
}

}  // namespace scape::tools
