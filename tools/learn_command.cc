// `scape learn --out M.scape [--report R.json] [database source] [learning options]`: learns a
// SCAPE model and its intuitive shape controls from a body database and prints the learner's report
// as JSON.
#include <iostream>
#include <memory>
#include <string>

#include "absl/strings/str_cat.h"
#include "core/learn/scape_learner.h"
#include "proto/model_io.h"
#include "tools/command.h"
#include "tools/database_source.h"
#include "tools/learning.h"

namespace scape::tools {
namespace {

struct LearnArgs {
  DatabaseSource source;
  LearnOptions options;
  std::string out, report;
  int control_samples = ShapeControlOptions().samples;
};

struct ControlsArgs {
  std::string model, out;
  ShapeControlOptions options;
};

int RunControlsCommand(const ControlsArgs& a) {
  auto model = LoadModel(a.model);
  if (!model.ok()) return Fail(model.status());
  auto out = LearnControlsInto(&*model, a.options);
  if (!out.ok())
    return Fail(
        absl::Status(out.status().code(), absl::StrCat(a.model, ": ", out.status().message())));
  const std::string path = a.out.empty() ? a.model : a.out;
  if (auto s = SaveModel(*model, path); !s.ok()) return Fail(s);
  (*out)["model"] = path;
  std::cout << out->dump(2) << "\n";
  return 0;
}

int RunLearnCommand(const LearnArgs& a) {
  auto out = RunLearn(a.source, a.options, a.out, a.control_samples);
  if (!out.ok()) return Fail(out.status());
  if (!a.report.empty()) {
    if (auto st = WriteJsonFile(a.report, *out); !st.ok()) return Fail(st);
  }
  std::cout << out->dump(2) << "\n";
  return 0;
}

}  // namespace

Command AddLearnCommand(CLI::App& app) {
  auto a = std::make_shared<LearnArgs>();
  CLI::App* learn = app.add_subcommand("learn", "learn a SCAPE model from a body database");
  a->source.AddOptions(learn);
  LearnOptions& o = a->options;
  learn->add_option("--out", a->out, "model file to write (.scape)")->required();
  learn->add_option("--report", a->report, "JSON report to write (also printed)");
  learn->add_option("--components", o.components, "shape components (0: by explained variance)")
      ->capture_default_str();
  learn
      ->add_option("--explained-variance", o.explained_variance,
                   "variance the chosen components explain")
      ->capture_default_str();
  learn->add_option("--max-components", o.max_components, "most shape components")
      ->capture_default_str();
  learn
      ->add_option("--joints-per-face", o.joints_per_face,
                   "adjacent joints each triangle's pose deformation depends on")
      ->capture_default_str();
  learn
      ->add_option("--pose-smoothness", o.pose_smoothness,
                   "smoothness of Q between adjacent triangles of a part")
      ->capture_default_str();
  learn
      ->add_option("--shape-smoothness", o.shape_smoothness,
                   "smoothness of D between adjacent triangles")
      ->capture_default_str();
  learn->add_option("--pose-ridge", o.pose_ridge, "ridge weight of the pose regressors")
      ->capture_default_str();
  learn
      ->add_option("--holdout-every", o.holdout_every,
                   "hold out every N-th mesh of each set for evaluation (0: none)")
      ->capture_default_str();
  learn
      ->add_option("--control-samples", a->control_samples,
                   "sampled bodies the intuitive shape controls are learned from (0: none)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  Command c;
  c.app = learn;
  c.run = [a] { return RunLearnCommand(*a); };
  return c;
}

Command AddControlsCommand(CLI::App& app) {
  auto a = std::make_shared<ControlsArgs>();
  CLI::App* cmd = app.add_subcommand(
      "controls", "learn a model's intuitive shape controls (height, weight, …) into its file");
  cmd->add_option("--model", a->model, "model file (.scape)")->required();
  cmd->add_option("--out", a->out, "model file to write (default: --model, replaced)");
  cmd->add_option("--samples", a->options.samples, "sampled bodies the controls are learned from")
      ->capture_default_str();
  cmd->add_option("--seed", a->options.seed, "seed of the samples")->capture_default_str();
  Command c;
  c.app = cmd;
  c.run = [a] { return RunControlsCommand(*a); };
  return c;
}

}  // namespace scape::tools
