#include "tools/fitting.h"

#include <chrono>
#include <filesystem>
#include <iostream>

#include <spdlog/spdlog.h>
#include <opencv2/core/mat.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/body/synthesizer.h"
#include "core/capture/fit_json.h"
#include "core/capture/fit_output.h"
#include "core/fit/hypothesis_evaluator.h"
#include "core/geometry/mesh_io.h"
#include "core/measure/measurements.h"
#include "core/measure/sequence_shape.h"
#include "core/silhouette/silhouette.h"
#include "core/util/file_io.h"
#include "core/util/fork_join_team.h"
#include "core/util/progress.h"
#include "core/util/status_macros.h"
#include "render/renderer_factory.h"
#include "tools/command.h"

namespace scape::tools {

using nlohmann::json;
namespace fs = std::filesystem;

int FailFitting(const absl::Status& status) {
  return Fail(status, {absl::StatusCode::kInvalidArgument, absl::StatusCode::kNotFound,
                       absl::StatusCode::kFailedPrecondition});
}

int PrintJsonOrFailFitting(const absl::StatusOr<json>& result) {
  if (!result.ok()) return FailFitting(result.status());
  std::cout << result->dump(2) << "\n";
  return 0;
}

void SearchArgs::Add(CLI::App* c) {
  FitFlags::Add(c, FitFlagSet::kAll);
  c->add_flag("--cold", cold_every_frame, "fit every frame from its silhouettes alone");
  c->add_option("--renderer", renderer, "cpu or osmesa")->capture_default_str();
  c->add_option("--fps", fps, "frame rate of the capture (timestamps and the BVH), > 0")
      ->capture_default_str();
  c->add_option("--start", start,
                "a body to start the first frame from: a JSON file with betas, body_pose, "
                "global_orient and transl (e.g. one line of a frames.jsonl)");
  c->add_option("--posture-invariant-shape", shape_frames,
                "the sequence's posture-invariant shape from this many of its frames, spread "
                "evenly (0: none): its measurements and their spread over the frames in the "
                "summary, the mesh as posture_invariant_shape.ply")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
}

absl::StatusOr<std::optional<FrameAccuracy>> Compare(const Capture& cap, const FrameFitResult& fit,
                                                     const TriMesh& mesh) {
  if (!cap.ground_truth) return std::optional<FrameAccuracy>();
  for (const FrameGroundTruth& g : cap.ground_truth->frames) {
    if (g.frame != fit.frame) continue;
    std::optional<Vertices> truth;
    if (!g.vertices_file.empty()) {
      SCAPE_ASSIGN_OR_RETURN(TriMesh t,
                             ReadMesh((fs::path(cap.folder) / g.vertices_file).string()));
      truth = std::move(t.vertices);
    }
    return std::optional<FrameAccuracy>(CompareFrame(fit, &mesh, g, truth ? &*truth : nullptr));
  }
  return std::optional<FrameAccuracy>();
}

absl::StatusOr<Fitted> FitCapture(std::shared_ptr<const ScapeModel> model, const Capture& cap,
                                  const SearchArgs& search, const std::string& out,
                                  const std::string& format, bool overlays, bool summary,
                                  const json& extra, bool report) {
  SCAPE_ASSIGN_OR_RETURN(auto renderer, MakeRenderer(search.renderer, "--renderer"));
  SequenceFitOptions options = search.Options();
  SCAPE_ASSIGN_OR_RETURN(const auto known, search.KnownMeasurements());
  if (absl::Status s = SetKnownMeasurements(*model, known, &options); !s.ok())
    return absl::Status(s.code(), absl::StrCat("--known: ", s.message()));
  SCAPE_ASSIGN_OR_RETURN(auto fitter, SequenceFitter::Create(model, cap.rig, renderer, options));
  if (!(search.fps > 0)) return absl::InvalidArgumentError("--fps must be > 0");
  if (format != "ply" && format != "obj")
    return absl::InvalidArgumentError(
        absl::StrCat("--format: expected ply or obj, got \"", format, "\""));
  FitOutputOptions oo;
  oo.folder = out;
  oo.mesh_format = format;
  oo.overlays = overlays;
  oo.fps = search.fps;
  oo.summary = summary;
  oo.report = report;
  SCAPE_ASSIGN_OR_RETURN(std::unique_ptr<FitOutputWriter> writer, FitOutputWriter::Create(oo));
  if (!search.start.empty()) {
    SCAPE_ASSIGN_OR_RETURN(const std::string text, ReadFileBytes(search.start));
    const std::string first_line = text.substr(0, text.find('\n'));
    auto start = BodyParamsFromJson(first_line);
    if (!start.ok())
      return absl::InvalidArgumentError(
          absl::StrCat("--start ", search.start, ": ", start.status().message()));
    SCAPE_RETURN_IF_ERROR(fitter->SetStart(*start));
  }
  ProgressDisplay progress("fit", "frames", static_cast<int64_t>(cap.frames.size()));
  int64_t frames_done = 0, evaluations_done = 0;
  for (const CaptureFrame& frame : cap.frames) {
    if (search.cold_every_frame) fitter->Reset();
    FitControl control;
    control.time_budget_s = search.time_budget_s;
    control.progress = [&](const FitProgress& p) {
      progress.Update(frames_done, evaluations_done + p.evaluations);
    };
    auto fit = fitter->FitFrame(frame.frame, search.fps > 0 ? frame.frame / search.fps : 0,
                                frame.masks, control);
    if (!fit.ok())
      return absl::Status(fit.status().code(),
                          absl::StrCat("frame ", frame.frame, ": ", fit.status().message()));
    SCAPE_ASSIGN_OR_RETURN(const TriMesh mesh, fitter->SynthesizeMesh(fit->params));
    SCAPE_ASSIGN_OR_RETURN(std::optional<FrameAccuracy> acc, Compare(cap, *fit, mesh));
    std::string line =
        absl::StrFormat("frame %d: precision %.3f recall %.3f cost %.3f, %d evaluations, %.2f s%s",
                        fit->frame, fit->precision, fit->recall, fit->cost, fit->evaluations,
                        fit->seconds, fit->tracked ? " (tracked)" : "");
    if (acc && acc->mpjpe_mm) line += absl::StrFormat(", MPJPE %.1f mm", *acc->mpjpe_mm);
    if (acc && acc->vertex_error_mm)
      line += absl::StrFormat(", vertex error %.1f mm", *acc->vertex_error_mm);
    spdlog::info("{}", line);
    std::vector<FitOverlay> views;
    if (!out.empty() && overlays) {
      SCAPE_ASSIGN_OR_RETURN(const std::vector<cv::Mat> rendered,
                             fitter->RenderSilhouettes(fit->params));
      for (int c = 0; c < cap.rig.NumCameras(); ++c)
        if (!frame.masks[c].empty())
          views.push_back({cap.rig.cameras[c].name, rendered[c], frame.masks[c]});
    }
    SCAPE_RETURN_IF_ERROR(writer->Add(*fit, &mesh, views, acc));
    evaluations_done += fit->evaluations;
    progress.Update(++frames_done, evaluations_done);
  }
  // The motion on the sequence's skeleton: rest joints of its shape.
  BodyMesh rest_body;
  if (!out.empty()) {
    BodyParams rest;
    rest.body_pose = Eigen::VectorXd::Zero(model->skeleton.NumPoseDofs());
    rest.betas = fitter->shape();
    SCAPE_ASSIGN_OR_RETURN(auto synth, Synthesizer::Create(model));
    SCAPE_RETURN_IF_ERROR(synth->Synthesize(rest, &rest_body));
  }
  json e = extra;
  if (search.shape_frames > 0 && !writer->frames().empty()) {
    // A shape that cannot be made leaves the fit whole: its error goes into the summary.
    const auto t0 = std::chrono::steady_clock::now();
    const auto made = [&]() -> absl::StatusOr<SequenceShape> {
      std::vector<BodyParams> params;
      for (const FrameFitResult& f : writer->frames()) params.push_back(f.params);
      SequenceShapeOptions so;
      so.max_frames = search.shape_frames;
      SCAPE_ASSIGN_OR_RETURN(auto synth, Synthesizer::Create(model));
      return PostureInvariantSequenceShape(*synth, params, so);
    }();
    absl::Status written = made.status();
    if (made.ok()) {
      e["posture_invariant_shape"] = SequenceShapeJson(*made);
      e["posture_invariant_shape"]["seconds"] =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      spdlog::info(
          "posture-invariant shape of {} frames: height {:.3f} m (sd {:.1f} mm), shape "
          "variation {:.1f} +- {:.1f} mm",
          made->frames, made->measurements.height, 1000 * made->spread.height, made->variation_mm,
          made->variation_sd_mm);
      if (!out.empty()) {
        const std::string path = (fs::path(out) / "posture_invariant_shape.ply").string();
        written = WriteMesh(path, {made->vertices, model->template_mesh.faces});
        if (written.ok()) e["posture_invariant_shape"]["mesh"] = "posture_invariant_shape.ply";
      }
    }
    if (!written.ok()) {
      spdlog::warn("no posture-invariant shape: {}", std::string(written.message()));
      e["posture_invariant_shape_error"] = std::string(written.message());
    }
  }
  Fitted result;
  SCAPE_ASSIGN_OR_RETURN(result.summary, writer->Finish(&model->skeleton, rest_body.joints, e));
  result.frames = writer->frames();
  result.accuracy = writer->accuracy();
  return result;
}

absl::StatusOr<json> RegisterCapture(std::shared_ptr<const ScapeModel> model, const Capture& cap,
                                     const RegisterArgs& a, const std::string& out, bool summary,
                                     const json& extra) {
  if (!cap.ground_truth)
    return absl::FailedPreconditionError(
        absl::StrCat(cap.folder, ": no ground_truth.json with truth meshes to register to"));
  if (a.threads < 1) return absl::InvalidArgumentError("--threads must be >= 1");
  SCAPE_ASSIGN_OR_RETURN(auto synth, Synthesizer::Create(model));
  SCAPE_ASSIGN_OR_RETURN(auto renderer, MakeRenderer("cpu"));
  HypothesisEvaluatorOptions eo = SequenceFitOptions().evaluator;
  eo.cost.a = a.cost_a;
  eo.supersample = a.supersample;
  SCAPE_ASSIGN_OR_RETURN(auto evaluator, HypothesisEvaluator::Create(model, cap.rig, renderer, eo));
  MeshRegistrationOptions ro;
  ro.betas = a.betas;
  ro.threads = a.threads;
  ro.iterations = a.iterations;
  ForkJoinTeam pool(a.threads);

  FitOutputOptions oo;
  oo.folder = out;
  oo.meshes = false;
  oo.bvh = false;
  oo.summary = summary;
  SCAPE_ASSIGN_OR_RETURN(std::unique_ptr<FitOutputWriter> writer, FitOutputWriter::Create(oo));
  json frames = json::array();  // registration figures per frame
  for (const CaptureFrame& frame : cap.frames) {
    const FrameGroundTruth* g = nullptr;
    for (const FrameGroundTruth& t : cap.ground_truth->frames)
      if (t.frame == frame.frame && !t.vertices_file.empty()) g = &t;
    if (g == nullptr) {
      spdlog::warn("frame {}: no truth mesh: not registered", frame.frame);
      continue;
    }
    const std::string path = (fs::path(cap.folder) / g->vertices_file).string();
    SCAPE_ASSIGN_OR_RETURN(const TriMesh truth, ReadMesh(path));
    // The start: the truth's pose where the capture knows it, else the rest pose moved onto the
    // truth's centroid; the mean shape (the registration finds the shape itself).
    BodyParams start;
    start.body_pose = Eigen::VectorXd::Zero(model->skeleton.NumPoseDofs());
    if (g->params && g->params->body_pose.size() == start.body_pose.size()) {
      start = *g->params;
      start.betas.resize(0);
    } else if (truth.vertices.rows() == model->NumVertices()) {
      start.transl =
          (truth.vertices.colwise().mean() - model->template_mesh.vertices.colwise().mean())
              .transpose();
    }
    const auto t0 = std::chrono::steady_clock::now();
    auto reg = RegisterToMesh(*synth, truth.vertices, start, ro, &pool);
    if (!reg.ok())
      return absl::Status(reg.status().code(), absl::StrCat(path, ": ", reg.status().message()));
    SCAPE_RETURN_IF_ERROR(evaluator->SetObservations(frame.masks));
    FrameFitResult fit;
    fit.frame = frame.frame;
    fit.params = reg->params;
    SCAPE_ASSIGN_OR_RETURN(fit.cost, evaluator->Evaluate(fit.params, {}, &fit.per_view));
    fit.precision = MeanOf(fit.per_view, &SilhouetteScore::precision);
    fit.recall = MeanOf(fit.per_view, &SilhouetteScore::recall);
    for (int v = 0; v < cap.rig.NumCameras(); ++v)
      if (!frame.masks[v].empty()) fit.views.push_back(cap.rig.cameras[v].name);
    BodyMesh body;
    SCAPE_RETURN_IF_ERROR(synth->Synthesize(fit.params, &body));
    for (int j = 0; j < model->skeleton.NumJoints(); ++j)
      fit.joints.emplace_back(model->skeleton.joint(j).name, body.joints.row(j).transpose());
    SCAPE_ASSIGN_OR_RETURN(const BodyMeasurements measured, MeasureBody(*synth, fit.params.betas));
    fit.measurements = MeasurementList(measured);
    fit.evaluations = reg->syntheses;
    fit.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const TriMesh mesh{body.vertices, model->template_mesh.faces};
    SCAPE_ASSIGN_OR_RETURN(std::optional<FrameAccuracy> acc, Compare(cap, fit, mesh));
    std::string line = absl::StrFormat(
        "frame %d: registered to %s, RMS %.1f mm (from %.1f) in %d iterations; its silhouettes: "
        "precision %.3f recall %.3f cost %.4f",
        fit.frame, g->vertices_file, 1e3 * reg->rms_m, 1e3 * reg->start_rms_m, reg->iterations,
        fit.precision, fit.recall, fit.cost);
    json j = {{"frame", fit.frame},
              {"rms_mm", 1e3 * reg->rms_m},
              {"mean_mm", 1e3 * reg->mean_m},
              {"start_rms_mm", 1e3 * reg->start_rms_m},
              {"iterations", reg->iterations},
              {"cost", fit.cost},
              {"precision", fit.precision},
              {"recall", fit.recall}};
    if (acc) {
      if (acc->mpjpe_mm) line += absl::StrFormat(", MPJPE %.1f mm", *acc->mpjpe_mm);
      j["accuracy"] = FrameAccuracyToJson(*acc);
    }
    spdlog::info("{}", line);
    frames.push_back(j);
    SCAPE_RETURN_IF_ERROR(writer->Add(fit, nullptr, {}, acc));
  }
  if (writer->frames().empty())
    return absl::FailedPreconditionError(
        absl::StrCat(cap.folder, ": no frame has a truth mesh to register to"));
  json e = extra;
  e["betas"] = a.betas;
  e["per_frame"] = frames;
  return writer->Finish(nullptr, {}, e);
}

}  // namespace scape::tools
