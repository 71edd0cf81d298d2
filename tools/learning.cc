#include "tools/learning.h"

#include <algorithm>
#include <chrono>

#include <spdlog/spdlog.h>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/util/progress.h"
#include "core/util/status_macros.h"
#include "proto/model_io.h"

namespace scape::tools {
namespace {

using nlohmann::json;

json ReportJson(const LearnReport& r, const std::string& model_path) {
  json steps = json::object();
  for (const auto& [name, s] : r.step_seconds) steps[name] = s;
  json by_k = json::array();
  for (size_t k = 0; k < r.shape_error_by_components_mm.size(); ++k)
    by_k.push_back({{"components", k + 1},
                    {"vertex_error_mm", r.shape_error_by_components_mm[k]},
                    {"heldout_coefficient_rms", k < r.heldout_shape_coefficient_rms.size()
                                                    ? json(r.heldout_shape_coefficient_rms[k])
                                                    : json(nullptr)}});
  json per_pose = json::array();
  for (const auto& e : r.heldout_pose_errors) {
    per_pose.push_back({{"pose", e.pose},
                        {"scape_mm", e.scape_mm},
                        {"rigid_mm", e.rigid_mm},
                        {"skinning_mm", e.skinning_mm < 0 ? json(nullptr) : json(e.skinning_mm)}});
  }
  return json{
      {"model", model_path},
      {"components", r.components},
      {"explained_variance", r.explained_variance},
      {"heldout_pose_vertex_error_mm", r.heldout_pose_vertex_error_mm},
      {"baseline_pose_vertex_error_mm", r.baseline_pose_vertex_error_mm},
      {"skinning_pose_vertex_error_mm",
       r.skinning_pose_vertex_error_mm < 0 ? json(nullptr) : json(r.skinning_pose_vertex_error_mm)},
      {"max_pose_vertex_error_mm", r.max_pose_vertex_error_mm},
      {"heldout_pose_errors", per_pose},
      {"heldout_shape_vertex_error_mm", r.heldout_shape_vertex_error_mm},
      {"shape_error_by_components", by_k},
      {"pose_meshes", {{"train", r.pose_meshes_train}, {"heldout", r.pose_meshes_heldout}}},
      {"shape_meshes", {{"train", r.shape_meshes_train}, {"heldout", r.shape_meshes_heldout}}},
      {"rotation_source", r.rotation_source},
      {"seconds", r.seconds},
      {"step_seconds", steps}};
}

}  // namespace

json ControlsJson(const ScapeModel& model) {
  const ShapeControlMaps& c = model.controls;
  if (c.empty()) return nullptr;
  json out = json::object();
  const auto& specs = ShapeControlSpecs();
  for (size_t i = 0; i < c.names.size(); ++i) {
    out[c.names[i]] = {{"unit", specs[i].unit},  // the names are the specs' (Validate)
                       {"mean", c.mean[i]},
                       {"stddev", c.stddev[i]}};
  }
  return out;
}

absl::StatusOr<json> LearnControlsInto(ScapeModel* model, const ShapeControlOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  SCAPE_ASSIGN_OR_RETURN(model->controls, LearnShapeControls(*model, options));
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info("learn: shape controls from {} sampled bodies ({:.1f} s)", options.samples, seconds);
  return json{{"controls", ControlsJson(*model)},
              {"control_samples", options.samples},
              {"control_seconds", seconds}};
}

absl::StatusOr<json> RunLearn(const DatabaseSource& source, const LearnOptions& options,
                              const std::string& model_path, int control_samples) {
  if (control_samples > 0) {
    ShapeControlOptions co;
    co.samples = control_samples;
    if (absl::Status st = co.Validate(); !st.ok())
      return absl::InvalidArgumentError(absl::StrCat("--control-samples: ", st.message()));
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto db = source.Load();
  if (!db.ok()) return db.status();
  const double load_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info("learn: database '{}' ready: {} vertices, {} pose and {} shape meshes ({:.1f} s)",
               db->name, db->template_mesh.NumVertices(), db->MeshesOf(DatabaseSet::kPose).size(),
               db->MeshesOf(DatabaseSet::kShape).size(), load_seconds);
  // The long stages on the terminal's progress line, and a log line as each ends.
  ProgressDisplay display("learn", "", 0);
  std::string last_done;
  const auto progress = [&](const std::string& step, double f) {
    display.UpdateFraction("learn: " + step, f);
    if (f >= 1 && step != last_done) spdlog::info("learn: {} done", step);
    if (f >= 1) last_done = step;
  };
  LearnReport report;
  auto model = LearnScapeModel(*db, options, &report, progress);
  if (!model.ok()) return model.status();
  model->metadata["date"] =
      absl::FormatTime("%Y-%m-%dT%H:%M:%SZ", absl::Now(), absl::UTCTimeZone());
  // The controls when the skeleton is human; a model whose controls cannot be learned is kept
  // without them, the report saying why.
  json controls = {{"controls", nullptr}};
  if (control_samples > 0) {
    absl::Status why = PartControlInputs(model->skeleton).status();
    if (why.ok()) {
      ShapeControlOptions co;
      co.samples = control_samples;
      absl::StatusOr<json> learned = LearnControlsInto(&*model, co);
      if (learned.ok()) {
        controls = std::move(*learned);
      } else {
        why = learned.status();
        model->controls = ShapeControlMaps();
      }
    }
    if (!why.ok()) {
      spdlog::warn("learn: no shape controls: {}", std::string(why.message()));
      controls["controls_skipped"] = std::string(why.message());
    }
  }
  SCAPE_RETURN_IF_ERROR(SaveModel(*model, model_path));
  json out = ReportJson(report, model_path);
  out.update(controls);
  out["database"] = db->name;
  out["database_seconds"] = load_seconds;
  out["vertices"] = model->NumVertices();
  out["faces"] = model->NumFaces();
  return out;
}

}  // namespace scape::tools
