// `scape tube-model --out M.scape`: writes a tube test model (a chain of rigid parts on a closed
// tube, any mesh size) and prints its sizes as JSON.
#include <iostream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "core/databases/tube_model.h"
#include "proto/model_io.h"
#include "tools/command.h"

namespace scape::tools {
namespace {

using nlohmann::json;

struct TubeModelArgs {
  TubeModelOptions options;
  std::string out;
};

int RunTubeModel(const TubeModelArgs& a) {
  auto model = MakeTubeModel(a.options);
  if (!model.ok()) return Fail(model.status());
  if (auto s = SaveModel(*model, a.out); !s.ok()) return Fail(s);
  std::cout << json{{"model", a.out},
                    {"vertices", model->NumVertices()},
                    {"faces", model->NumFaces()},
                    {"parts", model->skeleton.NumJoints()},
                    {"betas", model->NumBetas()}}
                   .dump(2)
            << "\n";
  return 0;
}

}  // namespace

Command AddTubeModelCommand(CLI::App& app) {
  auto a = std::make_shared<TubeModelArgs>();
  CLI::App* tube = app.add_subcommand(
      "tube-model", "write a tube test model (a chain of parts on a closed tube)");
  tube->add_option("--out", a->out, "model file to write (.scape)")->required();
  tube->add_option("--rings", a->options.rings, "rings of vertices")->capture_default_str();
  tube->add_option("--segments", a->options.segments, "vertices per ring")->capture_default_str();
  tube->add_option("--parts", a->options.parts, "rigid parts along the chain")
      ->capture_default_str();
  tube->add_option("--betas", a->options.betas, "shape components")->capture_default_str();
  tube->add_option("--seed", a->options.seed, "random seed")->capture_default_str();
  Command c;
  c.app = tube;
  c.run = [a] { return RunTubeModel(*a); };
  return c;
}

}  // namespace scape::tools
