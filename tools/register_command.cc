// `scape register --model M.scape --capture DIR --out DIR [--betas K]`: the model registered in
// 3D to a synthetic capture's truth meshes and the registered bodies' silhouettes scored (the best
// a fit could do with the model); writes DIR/frames.jsonl (as `scape fit` does, for `scape
// evaluate` or --start) and DIR/summary.json, prints the summary.
// `scape register scan --model M --scan S.ply|S.obj [--landmarks L.json] [--unit U] [--up A]
// --out DIR`: a real scan brought into the model's template correspondence
// (core/register/scan_registration.h); writes DIR/registered.ply (the template's vertices and
// faces on the scan: a mesh ready for a database), DIR/model_fit.ply, DIR/distance.csv (per vertex,
// its distance to the scan and whether it was matched), DIR/registration.png (scan, model fit,
// registered mesh coloured by distance: blue 0, red >= 20 mm) and DIR/registration.json, printed.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "core/capture/capture.h"
#include "core/capture/fit_json.h"
#include "core/geometry/mesh_io.h"
#include "core/geometry/mesh_preview.h"
#include "core/register/scan_registration.h"
#include "core/util/file_io.h"
#include "core/util/status_macros.h"
#include "proto/model_io.h"
#include "tools/command.h"
#include "tools/fitting.h"

namespace scape::tools {
namespace {

using nlohmann::json;

absl::StatusOr<json> RunRegister(const RegisterArgs& a) {
  SCAPE_ASSIGN_OR_RETURN(ScapeModel m, LoadModel(a.model));
  auto model = std::make_shared<const ScapeModel>(std::move(m));
  SCAPE_ASSIGN_OR_RETURN(const Capture cap, ReadCapture(a.capture, /*load_masks=*/true));
  return RegisterCapture(model, cap, a, a.out, /*summary=*/true,
                         {{"capture", a.capture}, {"model", a.model}});
}

struct RegisterScanArgs {
  std::string model = "out/default.scape", scan, landmarks, out;
  std::string unit = "m";  // m, cm, mm or metres per unit
  std::string up = "z";
  ScanRegistrationOptions options;
};

absl::StatusOr<double> ParseUnit(const std::string& unit) {
  if (unit == "m") return 1.0;
  if (unit == "dm") return 0.1;
  if (unit == "cm") return 0.01;
  if (unit == "mm") return 0.001;
  double v = 0;
  if (absl::SimpleAtod(unit, &v) && v > 0 && std::isfinite(v)) return v;
  return absl::InvalidArgumentError(
      absl::StrCat("--unit '", unit, "': expected m, dm, cm, mm or metres per unit (> 0)"));
}

absl::StatusOr<json> RunRegisterScan(const RegisterScanArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  SCAPE_ASSIGN_OR_RETURN(ScapeModel m, LoadModel(a.model));
  auto model = std::make_shared<const ScapeModel>(std::move(m));
  SCAPE_ASSIGN_OR_RETURN(std::unique_ptr<Synthesizer> synth, Synthesizer::Create(model));
  SCAPE_ASSIGN_OR_RETURN(const double unit, ParseUnit(a.unit));
  // Metres are checked for a body's extent; an explicit unit is taken as given.
  ScanReadOptions ro;
  ro.unit_m = a.unit == "m" ? 0.0 : unit;
  ro.up = a.up;
  SCAPE_ASSIGN_OR_RETURN(TargetSurface surface, ReadScan(a.scan, ro));
  SCAPE_ASSIGN_OR_RETURN(SurfaceIndex scan, SurfaceIndex::Build(std::move(surface), a.scan));
  std::vector<RegistrationMarker> landmarks;
  if (!a.landmarks.empty()) {
    SCAPE_ASSIGN_OR_RETURN(const Eigen::Matrix3d rotation, ScanRotation(a.up));
    SCAPE_ASSIGN_OR_RETURN(
        landmarks, ReadLandmarks(a.landmarks, model->NumVertices(), scan.target(), rotation, unit));
  }
  absl::StatusOr<ScanRegistrationResult> registered_scan =
      RegisterScan(*synth, scan, landmarks, a.options);
  if (!registered_scan.ok()) return Prefixed(a.scan, registered_scan.status());
  const ScanRegistrationResult& r = *registered_scan;

  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec) return absl::InvalidArgumentError(absl::StrCat(a.out, ": cannot create: ", ec.message()));
  const Faces& faces = model->template_mesh.faces;
  const TriMesh registered{r.registration.vertices, faces};
  SCAPE_RETURN_IF_ERROR(WriteMesh(a.out + "/registered.ply", registered));
  SCAPE_RETURN_IF_ERROR(WriteMesh(a.out + "/model_fit.ply", TriMesh{r.model_fit, faces}));
  std::ostringstream csv;
  csv << "vertex,distance_mm,matched\n";
  const Eigen::VectorXd& d = r.registration.distance;
  for (int i = 0; i < d.size(); ++i)
    csv << i << "," << 1000 * d[i] << "," << int{r.registration.matched[i]} << "\n";
  SCAPE_RETURN_IF_ERROR(WriteFileAtomically(a.out + "/distance.csv", csv.str()));
  PreviewOptions po;
  std::vector<double> heat(faces.rows());
  for (int f = 0; f < faces.rows(); ++f)
    heat[f] = (d[faces(f, 0)] + d[faces(f, 1)] + d[faces(f, 2)]) / 3 / 0.02;
  po.face_heat = {{}, {}, heat};
  SCAPE_RETURN_IF_ERROR(WriteMeshPreview(
      a.out + "/registration.png",
      {TriMesh{scan.target().points, scan.target().faces}, TriMesh{r.model_fit, faces}, registered},
      {}, po));

  Eigen::VectorXd sorted = d;
  std::sort(sorted.data(), sorted.data() + sorted.size());
  int matched = 0;
  for (uint8_t v : r.registration.matched) matched += v;
  json out = {
      {"scan", a.scan},
      {"model", a.model},
      {"unit_m", unit},
      {"up", a.up},
      {"scan_points", scan.target().points.rows()},
      {"scan_resolution_mm", 1000 * scan.resolution()},
      {"vertices", d.size()},
      {"heading_deg", r.heading_rad * 180 / 3.141592653589793},
      {"model_fit_rms_mm", 1000 * r.model_fit_rms_m},
      {"markers", r.markers.size()},
      {"landmarks_given", !landmarks.empty()},
      {"marker_rms_mm", 1000 * r.registration.marker_rms_m},
      {"rms_mm", 1000 * r.registration.rms_m},
      {"matched_fraction", static_cast<double>(matched) / std::max<Eigen::Index>(d.size(), 1)},
      {"distance_mean_mm", 1000 * d.mean()},
      {"distance_p95_mm", 1000 * sorted[static_cast<Eigen::Index>(0.95 * (d.size() - 1))]},
      {"distance_max_mm", 1000 * sorted[d.size() - 1]},
      {"registration_seconds", r.registration.seconds},
      {"seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()}};
  json params = json::object();
  AddBodyParamsJson(r.params, &params);
  out["model_fit_params"] = params;
  SCAPE_RETURN_IF_ERROR(WriteJsonFile(a.out + "/registration.json", out));
  return out;
}

}  // namespace

Command AddRegisterCommand(CLI::App& app) {
  auto a = std::make_shared<RegisterArgs>();
  CLI::App* reg = app.add_subcommand(
      "register",
      "register the model in 3D to a synthetic capture's truth meshes and score the registered "
      "bodies' silhouettes (the best a fit could do with the model)");
  reg->add_option("--model", a->model, "model file (.scape)")->capture_default_str();
  reg->add_option("--capture", a->capture, "capture folder with ground_truth.json (required)");
  reg->add_option("--out", a->out, "output folder (frames.jsonl, summary.json) (required)");
  reg->add_option("--betas", a->betas, "shape coefficients registered")->capture_default_str();
  reg->add_option("--threads", a->threads, "threads")->capture_default_str();
  reg->add_option("--iterations", a->iterations, "Levenberg-Marquardt iterations at most")
      ->capture_default_str();
  reg->add_option("--cost-a", a->cost_a, "the silhouette cost's weight, as for fit")
      ->capture_default_str();
  reg->add_option("--supersample", a->supersample, "the cost's supersampling, as for fit")
      ->capture_default_str();
  auto s = std::make_shared<RegisterScanArgs>();
  CLI::App* scan = reg->add_subcommand(
      "scan",
      "bring a real scan (PLY or OBJ mesh, any unit and up axis) into the model's template "
      "correspondence: model fit, then non-rigid registration (registered.ply, distance.csv, "
      "registration.png, registration.json)");
  scan->add_option("--model", s->model, "model file (.scape)")->capture_default_str();
  scan->add_option("--scan", s->scan, "scan mesh (.ply or .obj)")->required();
  scan->add_option("--landmarks", s->landmarks,
                   "landmark file (JSON: source_vertex with target_point or target_vertex); "
                   "without it markers are placed by a model fit");
  scan->add_option("--unit", s->unit, "the scan's unit: m, dm, cm, mm or metres per unit")
      ->capture_default_str();
  scan->add_option("--up", s->up, "the scan's up axis: x, y, z, -x, -y or -z")
      ->capture_default_str();
  scan->add_option("--out", s->out, "output folder")->required();
  scan->add_option("--betas", s->options.betas, "shape coefficients of the model fit")
      ->capture_default_str();
  scan->add_option("--headings", s->options.headings, "headings the model fit tries")
      ->capture_default_str();
  scan->add_option("--markers", s->options.markers, "automatic markers")->capture_default_str();
  scan->add_option("--threads", s->options.threads, "threads")->capture_default_str();
  reg->require_subcommand(0, 1);
  Command c;
  c.app = reg;
  c.run = [a, s, scan] {
    if (*scan) return PrintJsonOrFailFitting(RunRegisterScan(*s));
    if (a->capture.empty() || a->out.empty())
      return Fail(absl::InvalidArgumentError(
          "register: --capture and --out are required (or use `scape register scan`)"));
    return PrintJsonOrFailFitting(RunRegister(*a));
  };
  return c;
}

}  // namespace scape::tools
