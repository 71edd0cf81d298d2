// `scape evaluate --capture DIR --fits DIR/frames.jsonl --model M.scape [--out accuracy.json]
// [--rescore]`: accuracy of fitted frames (of `scape fit` or scape-client) against a synthetic
// capture's ground truth, per frame and summarized; with --rescore each fitted body is also scored
// against its frame's silhouettes with the fitter's cost.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"
#include "core/body/synthesizer.h"
#include "core/capture/accuracy.h"
#include "core/capture/capture.h"
#include "core/capture/fit_json.h"
#include "core/fit/hypothesis_evaluator.h"
#include "core/silhouette/silhouette.h"
#include "core/util/file_io.h"
#include "core/util/status_macros.h"
#include "proto/model_io.h"
#include "render/renderer_factory.h"
#include "tools/command.h"
#include "tools/fitting.h"

namespace scape::tools {
namespace {

using nlohmann::json;

struct EvaluateArgs {
  std::string capture, fits, model = "out/default.scape", out;
  bool rescore = false;
  double cost_a = SearchArgs().cost_a;
  int supersample = SearchArgs().supersample;
};

absl::StatusOr<json> RunEvaluate(const EvaluateArgs& a) {
  SCAPE_ASSIGN_OR_RETURN(ScapeModel m, LoadModel(a.model));
  auto model = std::make_shared<const ScapeModel>(std::move(m));
  SCAPE_ASSIGN_OR_RETURN(const Capture cap, ReadCapture(a.capture, a.rescore));
  if (!cap.ground_truth)
    return absl::FailedPreconditionError(
        absl::StrCat(a.capture, ": no ground_truth.json to evaluate against"));
  SCAPE_ASSIGN_OR_RETURN(auto synth, Synthesizer::Create(model));
  // --rescore: each body scored against its frame's silhouettes with the fitter's cost, as the
  // fit would have scored it (bodies edited by hand, or fitted elsewhere, checked the same way).
  std::unique_ptr<HypothesisEvaluator> evaluator;
  if (a.rescore) {
    SCAPE_ASSIGN_OR_RETURN(auto renderer, MakeRenderer("cpu"));
    HypothesisEvaluatorOptions eo = SequenceFitOptions().evaluator;
    eo.cost.a = a.cost_a;
    eo.supersample = a.supersample;
    SCAPE_ASSIGN_OR_RETURN(evaluator, HypothesisEvaluator::Create(model, cap.rig, renderer, eo));
  }
  SCAPE_ASSIGN_OR_RETURN(const std::string text, ReadFileBytes(a.fits));
  std::vector<FrameAccuracy> acc;
  json frames = json::array();
  int n = 0;
  for (const absl::string_view line : absl::StrSplit(text, '\n')) {
    ++n;
    if (line.empty()) continue;
    auto fit = FrameFitFromJson(std::string(line));
    if (!fit.ok())
      return absl::InvalidArgumentError(absl::StrCat(a.fits, ":", n, ": ", fit.status().message()));
    BodyMesh body;
    SCAPE_RETURN_IF_ERROR(synth->Synthesize(fit->params, &body));
    const TriMesh mesh{body.vertices, model->template_mesh.faces};
    SCAPE_ASSIGN_OR_RETURN(std::optional<FrameAccuracy> f, Compare(cap, *fit, mesh));
    if (!f) continue;
    json row = FrameAccuracyToJson(*f);
    if (evaluator) {
      const CaptureFrame* frame = nullptr;
      for (const CaptureFrame& c : cap.frames)
        if (c.frame == fit->frame) frame = &c;
      if (frame == nullptr)
        return absl::NotFoundError(absl::StrCat(a.fits, ":", n, ": frame ", fit->frame,
                                                " has no silhouettes in ", a.capture));
      SCAPE_RETURN_IF_ERROR(evaluator->SetObservations(frame->masks));
      std::vector<SilhouetteScore> views;
      SCAPE_ASSIGN_OR_RETURN(const double cost, evaluator->Evaluate(fit->params, {}, &views));
      row["rescored"] = {{"cost", cost},
                         {"precision", MeanOf(views, &SilhouetteScore::precision)},
                         {"recall", MeanOf(views, &SilhouetteScore::recall)}};
    }
    frames.push_back(std::move(row));
    acc.push_back(*f);
  }
  if (acc.empty())
    return absl::FailedPreconditionError(
        absl::StrCat(a.fits, ": no fitted frame has ground truth in ", a.capture));
  json out = AccuracyToJson(Summarize(acc));
  out["per_frame"] = frames;
  if (!a.out.empty()) SCAPE_RETURN_IF_ERROR(WriteJsonFile(a.out, out));
  return out;
}

}  // namespace

Command AddEvaluateCommand(CLI::App& app) {
  auto a = std::make_shared<EvaluateArgs>();
  CLI::App* ev = app.add_subcommand(
      "evaluate", "accuracy of fitted frames (a frames.jsonl) against a capture's ground truth");
  ev->add_option("--capture", a->capture, "capture folder with ground_truth.json")->required();
  ev->add_option("--fits", a->fits, "frames.jsonl of `scape fit` or `scape-client`")->required();
  ev->add_option("--model", a->model, "the model the fits used")->capture_default_str();
  ev->add_option("--out", a->out, "JSON to write");
  ev->add_flag("--rescore", a->rescore,
               "also score each fitted body against its frame's silhouettes with the fitter's cost "
               "(per frame: rescored cost, precision, recall)");
  ev->add_option("--cost-a", a->cost_a, "weight of the cost's body-outside-silhouette term")
      ->capture_default_str();
  ev->add_option("--supersample", a->supersample, "the cost's supersampling, as for fit")
      ->capture_default_str();
  Command c;
  c.app = ev;
  c.run = [a] { return PrintJsonOrFailFitting(RunEvaluate(*a)); };
  return c;
}

}  // namespace scape::tools
