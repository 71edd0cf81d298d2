// `scape fit`: fits a capture folder frame by frame (issue 5 §4; seed:
// scape-shape-and-pose-from-images §4 and §6), `scape evaluate`: accuracy of fitted frames against
// a synthetic capture's ground truth, `scape capture import`: a capture folder from a projection-
// matrix calibration and a mask per camera (e.g. the thu-wd real capture), and `scape bench fit`:
// the accuracy benchmark on held-out generator subjects (§6), `scape register`: the model
// registered in 3D to a synthetic capture's truth meshes (the best a fit could do with it).
//
//   scape fit --model M.scape --capture DIR --out DIR [search options] [--overlays] [--format
//   ply|obj]
//     writes DIR/frames.jsonl (one FrameFitToJson line per frame), DIR/meshes/<frame>.<format>,
//     DIR/motion.bvh, DIR/summary.json, DIR/overlays/<frame>/<camera>.png with --overlays
//   scape evaluate --capture DIR --fits DIR/frames.jsonl --model M.scape [--out accuracy.json]
//   scape capture import --projections P.txt --masks 'dir/WD2_{camera}_00020_segmented.png'
//       --width W --height H [--unit-scale s] [--up x,y,z] [--center] [--scale f] --out DIR
//   scape bench fit [--model M.scape|""] [--makehuman-model MH.scape|"" --makehuman-betas K
//       --makehuman-data DIR] --out DIR
//     a `registered` row per source (the floor), then the fits per condition
//   scape register --model M.scape --capture DIR --out DIR [--betas K]
//     writes DIR/frames.jsonl (as `scape fit` does, for `scape evaluate` or --start) and
//     DIR/summary.json
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/str_split.h"
#include "client/fit_flags.h"
#include "core/body/synthesizer.h"
#include "core/camera/rig_io.h"
#include "core/capture/accuracy.h"
#include "core/capture/capture.h"
#include "core/capture/fit_json.h"
#include "core/capture/fit_output.h"
#include "core/fit/hypothesis_evaluator.h"
#include "core/fit/mesh_registration.h"
#include "core/fit/sequence_fitter.h"
#include "core/geometry/mesh_io.h"
#include "core/measure/measurements.h"
#include "core/silhouette/silhouette.h"
#include "core/util/file_io.h"
#include "core/util/status_macros.h"
#include "core/util/worker_pool.h"
#include "proto/model_io.h"
#include "render/renderer_factory.h"
#include "tools/command.h"

namespace scape::tools {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "scape: error: %s\n", std::string(status.message()).c_str());
  const bool bad_input = status.code() == absl::StatusCode::kInvalidArgument ||
                         status.code() == absl::StatusCode::kNotFound ||
                         status.code() == absl::StatusCode::kFailedPrecondition;
  return bad_input ? 2 : 1;
}

absl::Status WriteJsonFile(const std::string& path, const json& j) {
  std::ofstream f(path);
  f << j.dump(2) << "\n";
  if (!f) return absl::InternalError(path + ": cannot write");
  return absl::OkStatus();
}

// The search options every fitting command shares: the fit flags (client/fit_flags.h) and the
// tool's own.
struct SearchArgs : FitFlags {
  double fps = 30;                // frame rate: timestamp_s = frame / fps
  bool cold_every_frame = false;  // no tracking: every frame from the silhouettes alone
  std::string renderer = "cpu";
  std::string start;  // a JSON line (frames.jsonl) the first frame starts from

  void Add(CLI::App* c) {
    FitFlags::Add(c, FitFlagSet::kAll);
    c->add_flag("--cold", cold_every_frame, "fit every frame from its silhouettes alone");
    c->add_option("--renderer", renderer, "cpu or osmesa")->capture_default_str();
    c->add_option("--fps", fps, "frame rate of the capture (timestamps and the BVH), > 0")
        ->capture_default_str();
    c->add_option("--start", start,
                  "a body to start the first frame from: a JSON file with betas, body_pose, "
                  "global_orient and transl (e.g. one line of a frames.jsonl)");
  }
};

struct FitArgs {
  std::string model = "out/default.scape";
  std::string capture, out, format = "ply";
  bool overlays = false;
  SearchArgs search;
};

struct Fitted {
  std::vector<FrameFit> frames;
  std::vector<FrameAccuracy> accuracy;  // when the capture has ground truth
  json summary;                         // FitSummaryJson with the caller's keys
};

// Accuracy of one fitted frame against the capture's truth for it (when there is one).
absl::StatusOr<std::optional<FrameAccuracy>> Compare(const Capture& cap, const FrameFit& fit,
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

// Fits every frame of a capture. Writes the output folder (core/capture/fit_output.h) under
// `out` when it is not empty, summary.json with `extra`'s keys when `summary` is set.
absl::StatusOr<Fitted> FitCapture(std::shared_ptr<const ScapeModel> model, const Capture& cap,
                                  const SearchArgs& search, const std::string& out,
                                  const std::string& format, bool overlays, bool summary = false,
                                  const json& extra = json::object()) {
  SCAPE_ASSIGN_OR_RETURN(auto renderer, MakeRenderer(search.renderer, "--renderer"));
  SCAPE_ASSIGN_OR_RETURN(auto fitter,
                         SequenceFitter::Create(model, cap.rig, renderer, search.Options()));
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
  for (const CaptureFrame& frame : cap.frames) {
    if (search.cold_every_frame) fitter->Reset();
    FitControl control;
    control.time_budget_s = search.time_budget_s;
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
  Fitted result;
  SCAPE_ASSIGN_OR_RETURN(result.summary, writer->Finish(&model->skeleton, rest_body.joints, extra));
  result.frames = writer->frames();
  result.accuracy = writer->accuracy();
  return result;
}

absl::StatusOr<json> RunFit(const FitArgs& a) {
  SCAPE_ASSIGN_OR_RETURN(ScapeModel m, LoadModel(a.model));
  auto model = std::make_shared<const ScapeModel>(std::move(m));
  SCAPE_ASSIGN_OR_RETURN(const Capture cap, ReadCapture(a.capture, /*load_masks=*/true));
  if (cap.frames.empty()) return absl::InvalidArgumentError(absl::StrCat(a.capture, ": no frames"));
  const json extra = {{"capture", a.capture}, {"model", a.model}, {"out", a.out}};
  SCAPE_ASSIGN_OR_RETURN(Fitted f, FitCapture(model, cap, a.search, a.out, a.format, a.overlays,
                                              /*summary=*/true, extra));
  return std::move(f.summary);
}

// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------

struct RegisterArgs {
  std::string model = "out/default.scape", capture, out;
  int betas = SearchArgs().betas;
  int threads = 2;
  int iterations = MeshRegistrationOptions().iterations;
  double cost_a = SearchArgs().cost_a;
  int supersample = SearchArgs().supersample;
};

// Registers the model to each truth mesh of the capture, then scores the registered body against
// the frame's silhouettes with the fitter's cost: beside a fit's frames.jsonl, a lower cost here
// means the search missed the better body, a higher one that the cost prefers the fit's. Writes
// out/frames.jsonl and, when `summary` is set, out/summary.json (with `extra`'s keys). Returns
// the summary: FitSummaryJson with the registration's betas and figures per frame (per_frame).
absl::StatusOr<json> RegisterCapture(std::shared_ptr<const ScapeModel> model, const Capture& cap,
                                     const RegisterArgs& a, const std::string& out,
                                     bool summary = false, const json& extra = json::object()) {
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
  WorkerPool pool(a.threads);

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
    FrameFit fit;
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

absl::StatusOr<json> RunRegister(const RegisterArgs& a) {
  SCAPE_ASSIGN_OR_RETURN(ScapeModel m, LoadModel(a.model));
  auto model = std::make_shared<const ScapeModel>(std::move(m));
  SCAPE_ASSIGN_OR_RETURN(const Capture cap, ReadCapture(a.capture, /*load_masks=*/true));
  return RegisterCapture(model, cap, a, a.out, /*summary=*/true,
                         {{"capture", a.capture}, {"model", a.model}});
}

struct ImportArgs {
  std::string projections, masks, out;
  int width = 0, height = 0, frame = 0;
  double unit_scale = 1.0, scale = 1.0;
  std::vector<double> up;
  bool center = false;
};

absl::StatusOr<json> RunImport(const ImportArgs& a) {
  ProjectionRigOptions o;
  o.unit_scale = a.unit_scale;
  o.width = a.width;
  o.height = a.height;
  o.center_horizontally = a.center;
  if (!a.up.empty()) {
    if (a.up.size() != 3) return absl::InvalidArgumentError("--up: expected x,y,z");
    o.up = Eigen::Vector3d(a.up[0], a.up[1], a.up[2]);
  }
  if (!(a.scale > 0 && a.scale <= 1))
    return absl::InvalidArgumentError("--scale: expected a factor in (0, 1]");
  if (a.masks.find("{camera}") == std::string::npos)
    return absl::InvalidArgumentError("--masks: the pattern needs {camera} where the name goes");
  SCAPE_ASSIGN_OR_RETURN(CameraRig full, ReadProjectionRig(a.projections, o));
  CameraRig rig = full;
  for (Camera& c : rig.cameras) c = c.Scaled(a.scale);
  std::vector<cv::Mat> masks;
  int found = 0;
  for (const Camera& c : full.cameras) {
    const std::string path = absl::StrReplaceAll(a.masks, {{"{camera}", c.name}});
    if (!fs::exists(path)) {
      masks.emplace_back();
      continue;
    }
    SCAPE_ASSIGN_OR_RETURN(cv::Mat m, LoadSilhouette(path, c));
    if (a.scale < 1) {
      cv::Mat small;
      const Camera& s = rig.cameras[masks.size()];
      cv::resize(m, small, cv::Size(s.width, s.height), 0, 0, cv::INTER_AREA);
      m = small > 127;
    }
    masks.push_back(m);
    ++found;
  }
  if (found == 0) return absl::NotFoundError(absl::StrCat("--masks: no file matches ", a.masks));
  SCAPE_RETURN_IF_ERROR(WriteCaptureRig(a.out, rig));
  SCAPE_RETURN_IF_ERROR(WriteCaptureFrame(a.out, rig, a.frame, masks));
  return json{{"capture", a.out},
              {"cameras", rig.NumCameras()},
              {"masks", found},
              {"width", rig.cameras[0].width},
              {"height", rig.cameras[0].height}};
}

// ---------------------------------------------------------------------------------------------

struct BenchFitArgs {
  // The MakeHuman source runs when its model and data are there; `scape bench learn` writes the
  // model to <out-dir>/<source>.scape, out/bench/makehuman.scape by default.
  std::string model = "out/default.scape", makehuman_model = "out/bench/makehuman.scape",
              makehuman_data = "../shared/makehuman";
  // Its shape space is richer: registered to held-out MakeHuman meshes, 6 of its 43 betas leave
  // 12 mm RMS and 12 leave 5 mm (`scape register`), where the default model's 6 leave 4 mm.
  int makehuman_betas = 12;
  std::string out = "out/bench/fit";
  int subjects = 2, frames = 4;
  std::string motion = "walk";
  uint64_t seed = 7;
  bool quick = false;  // fewer conditions (clean only)
  // The rows to run (registered, cold, track, cold_plain, cold_no_refine, track_no_jumps); empty:
  // all that the run has (registered only on clean silhouettes, the ablations not with --quick).
  std::vector<std::string> modes;
  SearchArgs search;
};

// Renders a held-out capture with `scape synth` itself (one code path for captures).
absl::Status SynthCapture(const std::string& cmdline) {
  CLI::App app;
  Command synth = AddSynthCommand(app);
  try {
    app.parse(cmdline, false);
  } catch (const CLI::ParseError& e) {
    return absl::InternalError(absl::StrCat("bench fit: synth arguments: ", e.what()));
  }
  if (synth.run() != 0) return absl::InternalError("bench fit: synth failed: " + cmdline);
  return absl::OkStatus();
}

absl::StatusOr<json> RunBenchFit(const BenchFitArgs& a) {
  const std::vector<std::string> known = {"registered", "cold",           "track",
                                          "cold_plain", "cold_no_refine", "track_no_jumps"};
  for (const std::string& m : a.modes)
    if (std::find(known.begin(), known.end(), m) == known.end())
      return absl::InvalidArgumentError(
          absl::StrCat("bench fit: --modes: '", m, "' is not one of ", absl::StrJoin(known, ", ")));
  const auto wanted = [&](const std::string& mode) {
    return a.modes.empty() || std::find(a.modes.begin(), a.modes.end(), mode) != a.modes.end();
  };
  struct Source {
    std::string name, model, generator;
    SearchArgs search;
  };
  std::vector<Source> sources;
  if (!a.model.empty()) sources.push_back({"default", a.model, "procedural", a.search});
  if (!a.makehuman_model.empty()) {
    if (fs::exists(a.makehuman_data) && fs::exists(a.makehuman_model)) {
      SearchArgs mh = a.search;
      mh.betas = a.makehuman_betas;
      sources.push_back({"makehuman", a.makehuman_model, "makehuman", mh});
    } else {
      spdlog::warn("bench fit: no MakeHuman model at '{}' or data at '{}': skipping it",
                   a.makehuman_model, a.makehuman_data);
    }
  }
  if (sources.empty())
    return absl::InvalidArgumentError(
        "bench fit: nothing to run: --model is \"\" and the MakeHuman source is skipped");
  json results = json::array();
  const std::string noise = "--dilate 1 --jitter 1.5 --blobs 2 --holes 2";
  for (const Source& s : sources) {
    SCAPE_ASSIGN_OR_RETURN(ScapeModel m, LoadModel(s.model));
    auto model = std::make_shared<const ScapeModel>(std::move(m));
    for (const bool noisy : {false, true}) {
      if (noisy && a.quick) continue;
      struct Condition {
        std::string name;
        SearchArgs search;
      };
      std::vector<Condition> conditions;
      SearchArgs cold = s.search, track = s.search;
      cold.cold_every_frame = true;
      conditions.push_back({"cold", cold});
      conditions.push_back({"track", track});
      if (!noisy && !a.quick) {
        SearchArgs plain = cold, norefine = cold, nojumps = track;
        plain.plain = true;
        norefine.refine_sweeps = norefine.track_refine_sweeps = 0;
        nojumps.no_jumps = true;
        conditions.push_back({"cold_plain", plain});
        conditions.push_back({"cold_no_refine", norefine});
        conditions.push_back({"track_no_jumps", nojumps});
      }
      std::erase_if(conditions, [&](const Condition& c) { return !wanted(c.name); });
      const bool floor = !noisy && wanted("registered");
      if (conditions.empty() && !floor) continue;
      const std::string dir =
          (fs::path(a.out) / absl::StrCat(s.name, noisy ? "_noisy" : "_clean")).string();
      std::string cmd = absl::StrCat("synth --generator ", s.generator, " --makehuman-data ",
                                     a.makehuman_data, " --subjects ", a.subjects, " --frames ",
                                     a.frames, " --motion ", a.motion, " --seed ", a.seed,
                                     " --ring 4 --width 320 --height 240 --overwrite --out ", dir);
      if (noisy) absl::StrAppend(&cmd, " ", noise);
      spdlog::info("bench fit: rendering {}", dir);
      SCAPE_RETURN_IF_ERROR(SynthCapture(cmd));
      SCAPE_ASSIGN_OR_RETURN(const Capture cap, ReadCapture(dir, true));
      // A row from a summary of `scape fit`'s kind, printed as it comes.
      auto add_row = [&](const std::string& mode, const json& summary) {
        json r = {{"model", s.name},
                  {"silhouettes", noisy ? "noisy" : "clean"},
                  {"mode", mode},
                  {"betas", s.search.betas},
                  {"frames", summary["frames"]}};
        for (const char* k : {"seconds_per_frame", "evaluations_per_frame", "tracked_frames",
                              "seconds_per_tracked_frame", "evaluations_per_tracked_frame"})
          r[k] = summary[k];
        for (const auto& [k, v] : summary["accuracy"].items()) r[k] = v;
        std::cout << absl::StrFormat(
                         "%-9s %-6s %-15s MPJPE %6.1f mm  vertex %6.1f mm  height %6.1f mm  "
                         "precision %.3f  recall %.3f  %5.2f s/frame  %6.0f evaluations/frame\n",
                         s.name, noisy ? "noisy" : "clean", mode, r.value("mpjpe_mm", -1.0),
                         r.value("vertex_error_mm", -1.0), r.value("height_error_mm", -1.0),
                         r.value("precision", 0.0), r.value("recall", 0.0),
                         r["seconds_per_frame"].get<double>(),
                         r["evaluations_per_frame"].get<double>())
                  << (r["tracked_frames"].get<int>() > 0
                          ? absl::StrFormat("%-9s %-6s %-15s %d tracked frames: %.2f s and %.0f "
                                            "evaluations each\n",
                                            "", "", "", r["tracked_frames"].get<int>(),
                                            r["seconds_per_tracked_frame"].get<double>(),
                                            r["evaluations_per_tracked_frame"].get<double>())
                          : std::string())
                  << std::flush;
        results.push_back(r);
      };
      if (floor) {
        // The floor: the model registered in 3D to the truth meshes with the searched betas (its
        // evaluations are syntheses); the silhouettes score it as they score a fit.
        RegisterArgs ra;
        ra.betas = s.search.betas;
        ra.threads = s.search.threads;
        ra.cost_a = s.search.cost_a;
        ra.supersample = s.search.supersample;
        SCAPE_ASSIGN_OR_RETURN(
            const json reg,
            RegisterCapture(model, cap, ra, (fs::path(dir) / "registered").string()));
        add_row("registered", reg);
      }
      for (const Condition& c : conditions) {
        // Each subject is its own sequence: fit them separately.
        Fitted all;
        for (int subject = 0; subject < a.subjects; ++subject) {
          Capture part = cap;
          part.frames.assign(cap.frames.begin() + subject * a.frames,
                             cap.frames.begin() + (subject + 1) * a.frames);
          const std::string out =
              (fs::path(dir) / "fits" / absl::StrCat(c.name, "_", subject)).string();
          SCAPE_ASSIGN_OR_RETURN(Fitted f, FitCapture(model, part, c.search, out, "ply", true));
          all.frames.insert(all.frames.end(), f.frames.begin(), f.frames.end());
          all.accuracy.insert(all.accuracy.end(), f.accuracy.begin(), f.accuracy.end());
        }
        add_row(c.name, FitSummaryJson(all.frames, all.accuracy));
      }
    }
  }
  if (results.empty())
    return absl::InvalidArgumentError(
        absl::StrCat("bench fit: --modes ", absl::StrJoin(a.modes, ","),
                     " selects no row of this run (the ablations are clean rows without --quick)"));
  json out = {{"benchmark", "fit"},
              {"views", 4},
              {"width", 320},
              {"height", 240},
              {"seed_paper",
               {{"precision", 0.8813},
                {"recall", 0.8509},
                {"height_error_mm", 5},
                {"evaluations_per_frame", 1500}}},
              {"results", results}};
  SCAPE_RETURN_IF_ERROR(WriteJsonFile((fs::path(a.out) / "bench_fit.json").string(), out));
  return out;
}

}  // namespace

Command AddFitCommands(CLI::App& app, CLI::App& bench) {
  auto fa = std::make_shared<FitArgs>();
  auto ea = std::make_shared<EvaluateArgs>();
  auto ia = std::make_shared<ImportArgs>();
  auto ba = std::make_shared<BenchFitArgs>();
  auto ra = std::make_shared<RegisterArgs>();
  Command c;
  CLI::App* fit = app.add_subcommand(
      "fit",
      "fit a capture folder: per frame JSON lines, meshes, overlays, and a BVH of the motion");
  fit->add_option("--model", fa->model, "model file (.scape)")->capture_default_str();
  fit->add_option("--capture", fa->capture, "capture folder (rig.json, frames/)")->required();
  fit->add_option("--out", fa->out, "output folder")->required();
  fit->add_option("--format", fa->format, "mesh format: ply or obj")->capture_default_str();
  fit->add_flag(
      "--overlays", fa->overlays,
      "write overlays/<frame>/<camera>.png (yellow both, red image only, blue body only)");
  fa->search.Add(fit);

  CLI::App* ev = app.add_subcommand(
      "evaluate", "accuracy of fitted frames (a frames.jsonl) against a capture's ground truth");
  ev->add_option("--capture", ea->capture, "capture folder with ground_truth.json")->required();
  ev->add_option("--fits", ea->fits, "frames.jsonl of `scape fit` or `scape-client`")->required();
  ev->add_option("--model", ea->model, "the model the fits used")->capture_default_str();
  ev->add_option("--out", ea->out, "JSON to write");
  ev->add_flag("--rescore", ea->rescore,
               "also score each fitted body against its frame's silhouettes with the fitter's cost "
               "(per frame: rescored cost, precision, recall)");
  ev->add_option("--cost-a", ea->cost_a, "weight of the cost's body-outside-silhouette term")
      ->capture_default_str();
  ev->add_option("--supersample", ea->supersample, "the cost's supersampling, as for fit")
      ->capture_default_str();

  CLI::App* reg = app.add_subcommand(
      "register",
      "register the model in 3D to a synthetic capture's truth meshes and score the registered "
      "bodies' silhouettes (the best a fit could do with the model)");
  reg->add_option("--model", ra->model, "model file (.scape)")->capture_default_str();
  reg->add_option("--capture", ra->capture, "capture folder with ground_truth.json")->required();
  reg->add_option("--out", ra->out, "output folder (frames.jsonl, summary.json)")->required();
  reg->add_option("--betas", ra->betas, "shape coefficients registered")->capture_default_str();
  reg->add_option("--threads", ra->threads, "threads")->capture_default_str();
  reg->add_option("--iterations", ra->iterations, "Levenberg-Marquardt iterations at most")
      ->capture_default_str();
  reg->add_option("--cost-a", ra->cost_a, "the silhouette cost's weight, as for fit")
      ->capture_default_str();
  reg->add_option("--supersample", ra->supersample, "the cost's supersampling, as for fit")
      ->capture_default_str();

  CLI::App* capture = app.add_subcommand("capture", "capture folders");
  capture->require_subcommand(1);
  CLI::App* imp = capture->add_subcommand(
      "import", "a capture folder from a projection-matrix calibration and one mask per camera");
  imp->add_option("--projections", ia->projections, "calibration text (K, dist, [R|t] blocks)")
      ->required();
  imp->add_option("--masks", ia->masks, "mask path pattern with {camera}")->required();
  imp->add_option("--width", ia->width, "image width, pixels")->required();
  imp->add_option("--height", ia->height, "image height, pixels")->required();
  imp->add_option("--unit-scale", ia->unit_scale, "metres per file unit")->capture_default_str();
  imp->add_option("--up", ia->up, "world up in file coordinates x,y,z")->delimiter(',');
  imp->add_flag("--center", ia->center, "centre the cameras horizontally on the origin");
  imp->add_option("--scale", ia->scale, "image scale factor in (0, 1]")->capture_default_str();
  imp->add_option("--frame", ia->frame, "frame number")->capture_default_str();
  imp->add_option("--out", ia->out, "capture folder to write")->required();

  CLI::App* bf = bench.add_subcommand(
      "fit",
      "accuracy of fitting held-out generator subjects: 4 views at 320x240, cold and tracking, "
      "clean and noisy (writes bench_fit.json)");
  bf->add_option("--model", ba->model, "default model (\"\": none, only the MakeHuman source)")
      ->capture_default_str();
  bf->add_option("--makehuman-model", ba->makehuman_model,
                 "a MakeHuman-learned model (skipped when absent; \"\": none)")
      ->capture_default_str();
  bf->add_option("--makehuman-betas", ba->makehuman_betas, "shape coefficients searched with it")
      ->capture_default_str();
  bf->add_option("--makehuman-data", ba->makehuman_data, "MakeHuman data folder")
      ->capture_default_str();
  bf->add_option("--subjects", ba->subjects, "held-out subjects")->capture_default_str();
  bf->add_option("--frames", ba->frames, "frames per subject")->capture_default_str();
  bf->add_option("--motion", ba->motion, "held-out motion: walk or random")->capture_default_str();
  bf->add_option("--subject-seed", ba->seed, "held-out subject and motion seed")
      ->capture_default_str();
  bf->add_option("--out", ba->out, "output folder")->capture_default_str();
  bf->add_flag("--quick", ba->quick, "clean silhouettes, cold and track only");
  bf->add_option("--modes", ba->modes,
                 "only these rows, comma-separated: registered, cold, track, cold_plain, "
                 "cold_no_refine, track_no_jumps (the ablations are clean rows without --quick)")
      ->delimiter(',');
  ba->search.Add(bf);

  c.app = fit;
  c.run = [fa, ea, ia, ba, ra, fit, ev, imp, bf, reg] {
    absl::StatusOr<json> out = absl::InternalError("no command");
    if (*fit) out = RunFit(*fa);
    if (*ev) out = RunEvaluate(*ea);
    if (*imp) out = RunImport(*ia);
    if (*bf) out = RunBenchFit(*ba);
    if (*reg) out = RunRegister(*ra);
    if (!out.ok()) return Fail(out.status());
    if (!*bf) std::cout << out->dump(2) << "\n";
    return 0;
  };
  c.chosen = [fit, ev, imp, bf, reg] { return *fit || *ev || *imp || *bf || *reg; };
  return c;
}

}  // namespace scape::tools
