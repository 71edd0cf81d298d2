// `scape synthesize --model M.scape [--betas ... | --measure name=value,... [--unrestricted]]
// [--body-pose ...] [--global-orient x,y,z] [--transl x,y,z] [--random-pose SEED] [--float]
// [--out mesh.ply]`: synthesizes one body, its shape from PCA coefficients or from measurements
// through the model's intuitive shape controls, writes its mesh and prints its pose, bounding box,
// joints, timings and, for measurements, each control's requested and measured value as JSON.
#include <chrono>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/body/synthesizer.h"
#include "core/geometry/mesh_io.h"
#include "core/measure/shape_controls.h"
#include "core/util/json.h"
#include "proto/model_io.h"
#include "tools/command.h"

namespace scape::tools {
namespace {

using nlohmann::json;

struct SynthesizeArgs {
  std::string model, out;
  std::vector<double> betas, body_pose, global_orient, transl;
  std::string measure;
  bool unrestricted = false;
  int random_pose_seed = -1;
  bool use_float = false;
};

json JointsJson(const Skeleton& skel,
                const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& joints) {
  json out = json::object();
  for (int j = 0; j < skel.NumJoints(); ++j) out[skel.joint(j).name] = JsonArray(joints.row(j));
  return out;
}

int RunSynthesize(const SynthesizeArgs& a) {
  auto loaded = LoadModel(a.model);
  if (!loaded.ok()) return Fail(loaded.status());
  auto model = std::make_shared<const ScapeModel>(std::move(*loaded));
  SynthesizerOptions opts;
  if (a.use_float) opts.precision = SynthesisPrecision::kFloat;
  const auto t0 = std::chrono::steady_clock::now();
  auto synthesizer = Synthesizer::Create(model, opts);
  if (!synthesizer.ok()) return Fail(synthesizer.status());
  const auto t1 = std::chrono::steady_clock::now();

  BodyParams params;
  params.body_pose = Eigen::VectorXd::Zero(model->skeleton.NumPoseDofs());
  if (a.random_pose_seed >= 0) {
    std::mt19937_64 rng(static_cast<uint64_t>(a.random_pose_seed));
    for (int j = 1; j < model->skeleton.NumJoints(); ++j) {
      const auto& jt = model->skeleton.joint(j);
      for (size_t d = 0; d < jt.dofs.size(); ++d) {
        params.body_pose[model->skeleton.DofOffset(j) + static_cast<int>(d)] =
            std::uniform_real_distribution<>(jt.dofs[d].min_angle, jt.dofs[d].max_angle)(rng);
      }
    }
  }
  if (!a.body_pose.empty())
    params.body_pose = Eigen::Map<const Eigen::VectorXd>(a.body_pose.data(), a.body_pose.size());
  params.betas =
      Eigen::Map<const Eigen::VectorXd>(a.betas.data(), static_cast<Eigen::Index>(a.betas.size()));
  json controls = nullptr;
  int control_iterations = 0;
  if (!a.measure.empty()) {
    if (!a.betas.empty())
      return Fail(absl::InvalidArgumentError("give --betas or --measure, not both"));
    auto values = ParseControlValues(a.measure);
    if (!values.ok()) return Fail(values.status());
    ControlRequest request;
    request.values = *values;
    if (a.unrestricted) request.kind = ControlMapKind::kUnrestricted;
    auto shaped = ShapeFromControls(**synthesizer, request);
    if (!shaped.ok())
      return Fail(absl::Status(shaped.status().code(),
                               absl::StrCat(a.model, ": ", shaped.status().message())));
    params.betas = shaped->shape.betas;
    params.part_betas = shaped->shape.part_betas;
    control_iterations = shaped->iterations;
    controls = json::object();
    const std::vector<std::string>& names = model->controls.names;
    for (size_t c = 0; c < names.size(); ++c) {
      controls[names[c]] = {{"requested", shaped->requested[c]},
                            {"measured", shaped->measured[c]},
                            {"given", static_cast<bool>(shaped->given[c])}};
    }
  } else if (a.unrestricted) {
    return Fail(absl::InvalidArgumentError("--unrestricted needs --measure"));
  }
  if (!a.global_orient.empty() && a.global_orient.size() != 3) {
    return Fail(absl::InvalidArgumentError("--global-orient needs 3 values"));
  }
  if (!a.transl.empty() && a.transl.size() != 3)
    return Fail(absl::InvalidArgumentError("--transl needs 3 values"));
  if (!a.global_orient.empty()) params.global_orient = Eigen::Vector3d(a.global_orient.data());
  if (!a.transl.empty()) params.transl = Eigen::Vector3d(a.transl.data());

  BodyMesh body;
  if (auto s = (*synthesizer)->Synthesize(params, &body); !s.ok()) return Fail(s);
  const auto t2 = std::chrono::steady_clock::now();
  if (!a.out.empty()) {
    TriMesh mesh{body.vertices, model->template_mesh.faces};
    if (auto s = WriteMesh(a.out, mesh); !s.ok()) return Fail(s);
  }
  const Eigen::Vector3d lo = body.vertices.colwise().minCoeff(),
                        hi = body.vertices.colwise().maxCoeff();
  json out{{"vertices", body.vertices.rows()},
           {"faces", model->NumFaces()},
           {"body_pose", JsonArray(params.body_pose)},
           {"bbox_min", JsonArray(lo)},
           {"bbox_max", JsonArray(hi)},
           {"joints", JointsJson(model->skeleton, body.joints)},
           {"factor_seconds", std::chrono::duration<double>(t1 - t0).count()},
           {"synthesis_seconds", std::chrono::duration<double>(t2 - t1).count()},
           {"mesh", a.out}};
  if (!controls.is_null()) {
    out["controls"] = controls;
    out["control_map"] = a.unrestricted ? "unrestricted" : "part_restricted";
    out["control_iterations"] = control_iterations;
  }
  std::cout << out.dump(2) << "\n";
  return 0;
}

}  // namespace

Command AddSynthesizeCommand(CLI::App& app) {
  auto a = std::make_shared<SynthesizeArgs>();
  CLI::App* synth =
      app.add_subcommand("synthesize", "synthesize one body from a model and print it as JSON");
  synth->add_option("--model", a->model, "model file (.scape)")->required();
  synth->add_option("--out", a->out, "mesh to write (.ply or .obj)");
  synth->add_option("--betas", a->betas, "shape coefficients, in standard deviations")
      ->delimiter(',');
  synth
      ->add_option("--body-pose", a->body_pose,
                   "joint angles, radians, in the skeleton's DOF order")
      ->delimiter(',');
  synth->add_option("--measure", a->measure,
                    "the body's measurements, name=value,… (height, weight in kg, arm_length, "
                    "leg_length, shoulder_width, chest_girth, waist_girth, hip_girth in metres; "
                    "the others the most likely for them)");
  synth->add_flag("--unrestricted", a->unrestricted,
                  "with --measure: every control shapes every part (Eq. 11) instead of its own");
  synth->add_option("--global-orient", a->global_orient, "root rotation, axis-angle, radians")
      ->delimiter(',');
  synth->add_option("--transl", a->transl, "root translation, metres")->delimiter(',');
  synth->add_option("--random-pose", a->random_pose_seed,
                    "sample body_pose uniformly within the joint limits");
  synth->add_flag("--float", a->use_float, "synthesize in single precision");
  Command c;
  c.app = synth;
  c.run = [a] { return RunSynthesize(*a); };
  return c;
}

}  // namespace scape::tools
