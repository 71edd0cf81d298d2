// `scape register --model M.scape --capture DIR --out DIR [--betas K]`: the model registered in
// 3D to a synthetic capture's truth meshes and the registered bodies' silhouettes scored (the best
// a fit could do with the model); writes DIR/frames.jsonl (as `scape fit` does, for `scape
// evaluate` or --start) and DIR/summary.json, prints the summary.
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "core/capture/capture.h"
#include "core/util/status_macros.h"
#include "proto/model_io.h"
#include "tools/command.h"
#include "tools/fitting.h"

namespace scape::tools {
namespace {

using nlohmann::json;

absl::StatusOr<json> RunRegister(const RegisterArgs& a) {
  SCAPE_ASSIGN_OR_RETURN(ScapeModel m, LoadModel(a.model));
  auto model = std::make_shared<const ScapeModel>(std::move(m));
  SCAPE_ASSIGN_OR_RETURN(const Capture cap, ReadCapture(a.capture, /*load_masks=*/true));
  return RegisterCapture(model, cap, a, a.out, /*summary=*/true,
                         {{"capture", a.capture}, {"model", a.model}});
}

}  // namespace

Command AddRegisterCommand(CLI::App& app) {
  auto a = std::make_shared<RegisterArgs>();
  CLI::App* reg = app.add_subcommand(
      "register",
      "register the model in 3D to a synthetic capture's truth meshes and score the registered "
      "bodies' silhouettes (the best a fit could do with the model)");
  reg->add_option("--model", a->model, "model file (.scape)")->capture_default_str();
  reg->add_option("--capture", a->capture, "capture folder with ground_truth.json")->required();
  reg->add_option("--out", a->out, "output folder (frames.jsonl, summary.json)")->required();
  reg->add_option("--betas", a->betas, "shape coefficients registered")->capture_default_str();
  reg->add_option("--threads", a->threads, "threads")->capture_default_str();
  reg->add_option("--iterations", a->iterations, "Levenberg-Marquardt iterations at most")
      ->capture_default_str();
  reg->add_option("--cost-a", a->cost_a, "the silhouette cost's weight, as for fit")
      ->capture_default_str();
  reg->add_option("--supersample", a->supersample, "the cost's supersampling, as for fit")
      ->capture_default_str();
  Command c;
  c.app = reg;
  c.run = [a] { return PrintJsonOrFailFitting(RunRegister(*a)); };
  return c;
}

}  // namespace scape::tools
