// `scape info --model M.scape`: prints the model's sizes, skeleton (each DOF with its axis and
// limits) and metadata as JSON.
#include <iostream>
#include <memory>
#include <numbers>
#include <string>

#include <nlohmann/json.hpp>

#include "core/util/json.h"
#include "proto/model_io.h"
#include "tools/command.h"
#include "tools/learning.h"

namespace scape::tools {
namespace {

using nlohmann::json;

int RunInfo(const std::string& model_path) {
  auto model = LoadModel(model_path);
  if (!model.ok()) return Fail(model.status());
  json joints = json::array();
  const Skeleton& skel = model->skeleton;
  for (int i = 0; i < skel.NumJoints(); ++i) {
    const Joint& j = skel.joint(i);
    // Each DOF as body_pose names it, with its axis in the body frame (the rest frame's column)
    // and its limits: what a body_pose written by hand has to follow.
    json dofs = json::array();
    for (size_t k = 0; k < j.dofs.size(); ++k) {
      const Eigen::Vector3d axis = j.frame.col(j.dofs[k].axis);
      dofs.push_back({{"name", skel.DofName(skel.DofOffset(i) + static_cast<int>(k))},
                      {"index", skel.DofOffset(i) + static_cast<int>(k)},
                      {"axis", JsonArray(axis)},
                      {"min_deg", j.dofs[k].min_angle * 180 / std::numbers::pi},
                      {"max_deg", j.dofs[k].max_angle * 180 / std::numbers::pi}});
    }
    joints.push_back({{"name", j.name},
                      {"parent", j.parent},
                      {"rest_position", JsonArray(j.rest_position)},
                      {"dofs", dofs}});
  }
  std::cout << json{{"vertices", model->NumVertices()},
                    {"faces", model->NumFaces()},
                    {"betas", model->NumBetas()},
                    {"shape_stddev", JsonArray(model->shape_stddev)},
                    {"pose_dofs", model->skeleton.NumPoseDofs()},
                    {"units", model->units},
                    {"up", JsonArray(model->up)},
                    {"joints", joints},
                    {"controls", ControlsJson(*model)},
                    {"metadata", model->metadata}}
                   .dump(2)
            << "\n";
  return 0;
}

}  // namespace

Command AddInfoCommand(CLI::App& app) {
  auto model = std::make_shared<std::string>();
  CLI::App* info =
      app.add_subcommand("info", "print a model's sizes, skeleton and metadata as JSON");
  info->add_option("--model", *model, "model file (.scape)")->required();
  Command c;
  c.app = info;
  c.run = [model] { return RunInfo(*model); };
  return c;
}

}  // namespace scape::tools
