// `scape preview --mesh F.ply [--mesh G.obj ...] [--parts M.scape] --out P.png`: flat-shaded views
// of meshes, one row each, coloured by the model's face parts with --parts, for looking at them.
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/geometry/mesh_io.h"
#include "core/geometry/mesh_preview.h"
#include "proto/model_io.h"
#include "tools/command.h"

namespace scape::tools {
namespace {

using nlohmann::json;

struct PreviewArgs {
  std::vector<std::string> meshes;
  std::string out, parts;
};

int RunPreview(const PreviewArgs& a) {
  std::vector<TriMesh> meshes;
  for (const std::string& p : a.meshes) {
    auto m = ReadMesh(p);
    if (!m.ok()) return Fail(m.status());
    meshes.push_back(std::move(*m));
  }
  std::vector<std::vector<int>> labels;
  if (!a.parts.empty()) {
    auto model = LoadModel(a.parts);
    if (!model.ok()) return Fail(model.status());
    for (const auto& m : meshes) {
      if (m.NumFaces() != model->NumFaces())
        return Fail(
            absl::InvalidArgumentError("--parts: the model's face count differs from a mesh's"));
      labels.push_back(model->face_part);
    }
  }
  if (auto s = WriteMeshPreview(a.out, meshes, labels); !s.ok()) return Fail(s);
  std::cout << json{{"preview", a.out}, {"meshes", meshes.size()}}.dump(2) << "\n";
  return 0;
}

}  // namespace

Command AddPreviewCommand(CLI::App& app) {
  auto a = std::make_shared<PreviewArgs>();
  CLI::App* preview = app.add_subcommand("preview", "paint flat-shaded views of meshes to a PNG");
  preview->add_option("--mesh", a->meshes, "meshes (.ply, .obj), one row each")->required();
  preview->add_option("--parts", a->parts, "model whose face parts colour the meshes");
  preview->add_option("--out", a->out, "PNG to write")->required();
  Command c;
  c.app = preview;
  c.run = [a] { return RunPreview(*a); };
  return c;
}

}  // namespace scape::tools
