// `scape`: the offline tool. Subcommands:
//   scape tube-model --out M.scape        writes a tube test model (any mesh size)
//   scape info --model M.scape            prints the model's sizes, skeleton and metadata as JSON
//   scape synthesize --model M.scape ...  synthesizes one body, writes the mesh, prints JSON
#include <chrono>
#include <cstdio>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/body/synthesizer.h"
#include "core/databases/tube_model.h"
#include "core/geometry/mesh_io.h"
#include "proto/model_io.h"

namespace {

using nlohmann::json;

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "scape: error: %s\n", std::string(status.message()).c_str());
  return status.code() == absl::StatusCode::kInvalidArgument ? 2 : 1;
}

json JointsJson(const scape::Skeleton& skel,
                const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& joints) {
  json out = json::object();
  for (int j = 0; j < skel.NumJoints(); ++j)
    out[skel.joint(j).name] = {joints(j, 0), joints(j, 1), joints(j, 2)};
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"scape: learn SCAPE body models, synthesize bodies and captures, fit and evaluate"};
  app.require_subcommand(1);
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")
      ->capture_default_str();

  // tube-model
  auto* tube = app.add_subcommand("tube-model",
                                  "write a tube test model (a chain of parts on a closed tube)");
  scape::TubeModelOptions tube_opts;
  std::string tube_out;
  tube->add_option("--out", tube_out, "model file to write (.scape)")->required();
  tube->add_option("--rings", tube_opts.rings, "rings of vertices")->capture_default_str();
  tube->add_option("--segments", tube_opts.segments, "vertices per ring")->capture_default_str();
  tube->add_option("--parts", tube_opts.parts, "rigid parts along the chain")
      ->capture_default_str();
  tube->add_option("--betas", tube_opts.betas, "shape components")->capture_default_str();
  tube->add_option("--seed", tube_opts.seed, "random seed")->capture_default_str();

  // info
  auto* info = app.add_subcommand("info", "print a model's sizes, skeleton and metadata as JSON");
  std::string info_model;
  info->add_option("--model", info_model, "model file (.scape)")->required();

  // synthesize
  auto* synth =
      app.add_subcommand("synthesize", "synthesize one body from a model and print it as JSON");
  std::string synth_model, synth_out;
  std::vector<double> betas, body_pose, global_orient, transl;
  int random_pose_seed = -1;
  bool use_float = false;
  synth->add_option("--model", synth_model, "model file (.scape)")->required();
  synth->add_option("--out", synth_out, "mesh to write (.ply or .obj)");
  synth->add_option("--betas", betas, "shape coefficients, in standard deviations")->delimiter(',');
  synth->add_option("--body-pose", body_pose, "joint angles, radians, in the skeleton's DOF order")
      ->delimiter(',');
  synth->add_option("--global-orient", global_orient, "root rotation, axis-angle, radians")
      ->delimiter(',');
  synth->add_option("--transl", transl, "root translation, metres")->delimiter(',');
  synth->add_option("--random-pose", random_pose_seed,
                    "sample body_pose uniformly within the joint limits");
  synth->add_flag("--float", use_float, "synthesize in single precision");

  CLI11_PARSE(app, argc, argv);
  spdlog::set_level(spdlog::level::from_str(log_level));

  if (*tube) {
    auto model = scape::MakeTubeModel(tube_opts);
    if (!model.ok()) return Fail(model.status());
    if (auto s = scape::SaveModel(*model, tube_out); !s.ok()) return Fail(s);
    std::cout << json{{"model", tube_out},
                      {"vertices", model->NumVertices()},
                      {"faces", model->NumFaces()},
                      {"parts", model->skeleton.NumJoints()},
                      {"betas", model->NumBetas()}}
                     .dump(2)
              << "\n";
    return 0;
  }

  if (*info) {
    auto model = scape::LoadModel(info_model);
    if (!model.ok()) return Fail(model.status());
    json joints = json::array();
    for (const auto& j : model->skeleton.joints()) {
      joints.push_back(
          {{"name", j.name},
           {"parent", j.parent},
           {"rest_position", {j.rest_position.x(), j.rest_position.y(), j.rest_position.z()}},
           {"dofs", j.dofs.size()}});
    }
    std::cout << json{{"vertices", model->NumVertices()},
                      {"faces", model->NumFaces()},
                      {"betas", model->NumBetas()},
                      {"pose_dofs", model->skeleton.NumPoseDofs()},
                      {"units", model->units},
                      {"up", {model->up.x(), model->up.y(), model->up.z()}},
                      {"joints", joints},
                      {"metadata", model->metadata}}
                     .dump(2)
              << "\n";
    return 0;
  }

  if (*synth) {
    auto loaded = scape::LoadModel(synth_model);
    if (!loaded.ok()) return Fail(loaded.status());
    auto model = std::make_shared<const scape::ScapeModel>(std::move(*loaded));
    scape::SynthesizerOptions opts;
    if (use_float) opts.precision = scape::SynthesisPrecision::kFloat;
    const auto t0 = std::chrono::steady_clock::now();
    auto synthesizer = scape::Synthesizer::Create(model, opts);
    if (!synthesizer.ok()) return Fail(synthesizer.status());
    const auto t1 = std::chrono::steady_clock::now();

    scape::BodyParams params;
    params.body_pose = Eigen::VectorXd::Zero(model->skeleton.NumPoseDofs());
    if (random_pose_seed >= 0) {
      std::mt19937_64 rng(static_cast<uint64_t>(random_pose_seed));
      for (int j = 1; j < model->skeleton.NumJoints(); ++j) {
        const auto& jt = model->skeleton.joint(j);
        for (size_t d = 0; d < jt.dofs.size(); ++d) {
          params.body_pose[model->skeleton.DofOffset(j) + static_cast<int>(d)] =
              std::uniform_real_distribution<>(jt.dofs[d].min_angle, jt.dofs[d].max_angle)(rng);
        }
      }
    }
    if (!body_pose.empty())
      params.body_pose = Eigen::Map<Eigen::VectorXd>(body_pose.data(), body_pose.size());
    params.betas =
        Eigen::Map<Eigen::VectorXd>(betas.data(), static_cast<Eigen::Index>(betas.size()));
    if (!global_orient.empty() && global_orient.size() != 3) {
      return Fail(absl::InvalidArgumentError("--global-orient needs 3 values"));
    }
    if (!transl.empty() && transl.size() != 3)
      return Fail(absl::InvalidArgumentError("--transl needs 3 values"));
    if (!global_orient.empty()) params.global_orient = Eigen::Vector3d(global_orient.data());
    if (!transl.empty()) params.transl = Eigen::Vector3d(transl.data());

    scape::BodyMesh body;
    if (auto s = (*synthesizer)->Synthesize(params, &body); !s.ok()) return Fail(s);
    const auto t2 = std::chrono::steady_clock::now();
    if (!synth_out.empty()) {
      scape::TriMesh mesh{body.vertices, model->template_mesh.faces};
      if (auto s = scape::WriteMesh(synth_out, mesh); !s.ok()) return Fail(s);
    }
    const Eigen::Vector3d lo = body.vertices.colwise().minCoeff(),
                          hi = body.vertices.colwise().maxCoeff();
    std::vector<double> pose_out(params.body_pose.data(),
                                 params.body_pose.data() + params.body_pose.size());
    std::cout << json{{"vertices", body.vertices.rows()},
                      {"faces", model->NumFaces()},
                      {"body_pose", pose_out},
                      {"bbox_min", {lo.x(), lo.y(), lo.z()}},
                      {"bbox_max", {hi.x(), hi.y(), hi.z()}},
                      {"joints", JointsJson(model->skeleton, body.joints)},
                      {"factor_seconds", std::chrono::duration<double>(t1 - t0).count()},
                      {"synthesis_seconds", std::chrono::duration<double>(t2 - t1).count()},
                      {"mesh", synth_out}}
                     .dump(2)
              << "\n";
    return 0;
  }
  return 0;
}
