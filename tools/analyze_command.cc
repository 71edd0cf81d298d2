// `scape analyze --database DB --out DIR`: posture-invariant shape analysis of a body database
// (seed: posture-invariant-shape-analysis §3.2–§4.3). Writes to DIR:
//   analysis.json      per space (posture_invariant: PCA on the local coordinates and scale;
//                      standard: PCA on the vertices after generalized Procrustes analysis) its
//                      variances and, for k = 1 … K, compactness, generalization and specificity
//                      with their standard errors (core/analysis/shape_space.h); each mesh's scale
//                      (mean geodesic distance, metres) with its standard error
//   compactness.png, generalization.png, specificity.png   the curves of both spaces (the last
//                      two relative to their value at k = 1: the spaces' distances differ in kind)
//   components_posture_invariant.png, components_standard.png   the mean and each of the first
//                      components at ±3 standard deviations (rows), reconstructed from the local
//                      coordinates on the template (§3.4) or read off the vertices

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/analysis/geodesic.h"
#include "core/analysis/local_coordinates.h"
#include "core/analysis/reconstruct.h"
#include "core/analysis/shape_space.h"
#include "core/databases/database.h"
#include "core/geometry/mesh_preview.h"
#include "core/util/json.h"
#include "core/util/log.h"
#include "tools/command.h"

namespace scape::tools {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

struct AnalyzeArgs {
  std::string database;
  std::string out;
  int components = 20;
  int specificity_samples = 200;
  int scale_sources = 16;
  int preview_components = 3;
  uint64_t seed = 1;
};

json CurveJson(const QualityCurve& c) {
  return {{"value", c.value}, {"standard_error", c.standard_error}};
}

// A line chart of curves over k = 1 … K (each with its ± standard error band as thin lines).
struct Series {
  std::string name;
  const QualityCurve* curve;
  cv::Scalar colour;
};
absl::Status WriteChart(const std::string& path, const std::string& title, const std::string& unit,
                        const std::vector<Series>& series) {
  const int w = 640, h = 420, left = 80, right = 20, top = 40, bottom = 50;
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  size_t n = 0;
  for (const Series& s : series) {
    n = std::max(n, s.curve->value.size());
    for (size_t k = 0; k < s.curve->value.size(); ++k) {
      lo = std::min(lo, s.curve->value[k] - s.curve->standard_error[k]);
      hi = std::max(hi, s.curve->value[k] + s.curve->standard_error[k]);
    }
  }
  if (n == 0) return absl::InvalidArgumentError("chart: no values");
  lo = std::min(lo, 0.0);
  if (!(hi > lo)) hi = lo + 1;
  const auto px = [&](double k) {
    return left + (n > 1 ? (k - 1) / (n - 1.0) : 0.5) * (w - left - right);
  };
  const auto py = [&](double v) { return top + (hi - v) / (hi - lo) * (h - top - bottom); };
  cv::rectangle(img, {left, top}, {w - right, h - bottom}, cv::Scalar(0, 0, 0), 1);
  for (int t = 0; t <= 4; ++t) {
    const double v = lo + (hi - lo) * t / 4;
    cv::putText(img, cv::format("%.3g", v), {5, static_cast<int>(py(v)) + 4},
                cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0));
  }
  for (size_t k = 1; k <= n; ++k)
    if (n <= 10 || k % 5 == 0 || k == 1)
      cv::putText(img, std::to_string(k), {static_cast<int>(px(k)) - 4, h - bottom + 16},
                  cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0));
  cv::putText(img, title + " (" + unit + ")", {left, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.55,
              cv::Scalar(0, 0, 0));
  cv::putText(img, "components k", {w / 2 - 40, h - 12}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
              cv::Scalar(0, 0, 0));
  int legend = top + 18;
  for (const Series& s : series) {
    const auto& v = s.curve->value;
    const auto& e = s.curve->standard_error;
    for (size_t k = 1; k < v.size(); ++k) {
      const cv::Point a(static_cast<int>(px(k)), static_cast<int>(py(v[k - 1])));
      const cv::Point b(static_cast<int>(px(k + 1)), static_cast<int>(py(v[k])));
      cv::line(img, a, b, s.colour, 2, cv::LINE_AA);
    }
    for (size_t k = 0; k < v.size(); ++k) {
      const int x = static_cast<int>(px(k + 1));
      cv::line(img, {x, static_cast<int>(py(v[k] - e[k]))}, {x, static_cast<int>(py(v[k] + e[k]))},
               s.colour, 1);
      cv::circle(img, {x, static_cast<int>(py(v[k]))}, 3, s.colour, cv::FILLED);
    }
    cv::line(img, {w - right - 190, legend - 4}, {w - right - 165, legend - 4}, s.colour, 2);
    cv::putText(img, s.name, {w - right - 160, legend}, cv::FONT_HERSHEY_SIMPLEX, 0.45, s.colour);
    legend += 18;
  }
  if (!cv::imwrite(path, img)) return absl::InternalError(absl::StrCat(path, ": cannot write"));
  return absl::OkStatus();
}

int RunAnalyze(const AnalyzeArgs& a) {
  auto db = ReadDatabase(a.database);
  if (!db.ok()) return Fail(db.status());
  const int m = static_cast<int>(db->meshes.size());
  if (m < 3)
    return Fail(absl::InvalidArgumentError(absl::StrCat(
        a.database, ": a shape analysis needs at least 3 meshes, the database has ", m)));
  std::error_code ec;
  fs::create_directories(a.out, ec);
  if (ec) return Fail(absl::InternalError(absl::StrCat(a.out, ": ", ec.message())));
  const Faces& faces = db->template_mesh.faces;
  const int nv = db->template_mesh.NumVertices();
  auto topology = LaplaceTopology::Create(faces, nv);
  if (!topology.ok()) return Fail(topology.status());
  // Features of both spaces.
  Eigen::MatrixXd local(m, 3 * nv + 1), standard(m, 3 * nv);
  json scales = json::array();
  std::vector<Vertices> meshes;
  for (int i = 0; i < m; ++i) {
    const DatabaseMesh& mesh = db->meshes[i];
    auto omega = LocalCoordinates(*topology, mesh.vertices);
    if (!omega.ok())
      return Fail(
          absl::InvalidArgumentError(absl::StrCat(mesh.file, ": ", omega.status().message())));
    auto scale = MeanGeodesicDistance({mesh.vertices, faces}, a.scale_sources, a.seed);
    if (!scale.ok())
      return Fail(
          absl::InvalidArgumentError(absl::StrCat(mesh.file, ": ", scale.status().message())));
    local.row(i).head(3 * nv) = Eigen::Map<const Eigen::RowVectorXd>(omega->data(), 3 * nv);
    local(i, 3 * nv) = scale->mean;
    scales.push_back({{"mesh", mesh.file},
                      {"scale_m", scale->mean},
                      {"standard_error_m", scale->standard_error}});
    meshes.push_back(mesh.vertices);
  }
  auto aligned = GeneralizedProcrustes(meshes);
  if (!aligned.ok()) return Fail(aligned.status());
  for (int i = 0; i < m; ++i)
    standard.row(i) = Eigen::Map<const Eigen::RowVectorXd>((*aligned)[i].data(), 3 * nv);
  CoreLog().info("analyze: {} meshes of {} vertices; measuring both spaces", m, nv);
  if (a.components > m - 2)
    CoreLog().warn(
        "analyze: {} meshes measure at most {} components (a left-out space holds m - 2)", m,
        m - 2);
  QualityOptions qo;
  qo.max_components = a.components;
  qo.specificity_samples = a.specificity_samples;
  qo.seed = a.seed;
  auto q_local = MeasureQuality(local, RootMeanSquareDistance, qo);
  auto q_standard = MeasureQuality(standard, MeanVertexDistance, qo);
  if (!q_local.ok()) return Fail(q_local.status());
  if (!q_standard.ok()) return Fail(q_standard.status());
  auto s_local = LearnShapeSpace(local, a.components);
  auto s_standard = LearnShapeSpace(standard, a.components);
  if (!s_local.ok() || !s_standard.ok())
    return Fail(!s_local.ok() ? s_local.status() : s_standard.status());
  const auto space_json = [](const ShapeSpace& s, const ShapeSpaceQuality& q,
                             const std::string& distance) {
    return json{{"variances", JsonArray(s.variances)},
                {"total_variance", s.total_variance},
                {"distance", distance},
                {"compactness", CurveJson(q.compactness)},
                {"generalization", CurveJson(q.generalization)},
                {"specificity", CurveJson(q.specificity)}};
  };
  const json out = {
      {"database", a.database},
      {"meshes", m},
      {"vertices", nv},
      {"posture_invariant",
       space_json(*s_local, *q_local,
                  "root mean square of the local coordinates' differences, metres")},
      {"standard", space_json(*s_standard, *q_standard, "mean vertex distance, metres")},
      {"scales", scales}};
  if (absl::Status s = WriteJsonFile(a.out + "/analysis.json", out); !s.ok()) return Fail(s);
  // The spaces' distances differ in kind, so generalization and specificity are drawn relative
  // to each curve's value at k = 1 (analysis.json has them as measured).
  const auto relative = [](const QualityCurve& c) {
    QualityCurve r = c;
    const double first = c.value.empty() || !(c.value[0] > 0) ? 1.0 : c.value[0];
    for (size_t k = 0; k < c.value.size(); ++k) {
      r.value[k] /= first;
      r.standard_error[k] /= first;
    }
    return r;
  };
  const QualityCurve g_local = relative(q_local->generalization),
                     g_standard = relative(q_standard->generalization),
                     s_local_rel = relative(q_local->specificity),
                     s_standard_rel = relative(q_standard->specificity);
  const cv::Scalar red(40, 40, 200), blue(200, 90, 30);
  for (const auto& [name, unit, lq, sq] :
       std::vector<std::tuple<std::string, std::string, const QualityCurve*, const QualityCurve*>>{
           {"compactness", "fraction of the variance", &q_local->compactness,
            &q_standard->compactness},
           {"generalization", "relative to k = 1", &g_local, &g_standard},
           {"specificity", "relative to k = 1", &s_local_rel, &s_standard_rel}}) {
    if (absl::Status s = WriteChart(a.out + "/" + name + ".png", name, unit,
                                    {{"posture-invariant", lq, red}, {"standard PCA", sq, blue}});
        !s.ok())
      return Fail(s);
  }
  // Components at ±3 standard deviations.
  const int k =
      std::min({a.preview_components, s_local->NumComponents(), s_standard->NumComponents()});
  std::vector<TriMesh> local_rows, standard_rows;
  for (int c = -1; c < k; ++c) {
    for (const double sign : {-3.0, 3.0}) {
      if (c < 0 && sign > 0) continue;  // the mean once
      Eigen::VectorXd w = Eigen::VectorXd::Zero(std::max(c + 1, 1));
      if (c >= 0) w[c] = sign;
      const Eigen::VectorXd lf = s_local->FromWeights(w);
      LocalOffsets omega = Eigen::Map<const LocalOffsets>(lf.data(), nv, 3);
      ReconstructOptions ro;
      ro.lbfgs_iterations = 50;
      // A component at −3σ can take the scale below 0; the answer then keeps its own size.
      ro.scale = std::max(lf[3 * nv], 0.0);
      if (!(lf[3 * nv] > 0))
        CoreLog().warn("analyze: component {} at {:+.0f} sigma has scale {:.3f} m; not rescaled",
                       c + 1, sign, lf[3 * nv]);
      ro.scale_sources = a.scale_sources;
      ro.scale_seed = a.seed;
      auto r = Reconstruct(*topology, omega, db->template_mesh.vertices, ro);
      if (!r.ok()) return Fail(r.status());
      local_rows.push_back({r->vertices, faces});
      const Eigen::VectorXd sf = s_standard->FromWeights(w);
      standard_rows.push_back({Eigen::Map<const Vertices>(sf.data(), nv, 3), faces});
    }
  }
  PreviewOptions po;
  po.view_width = 160;
  po.view_height = 240;
  po.view_angles_deg = {0, 90};
  if (absl::Status s =
          WriteMeshPreview(a.out + "/components_posture_invariant.png", local_rows, {}, po);
      !s.ok())
    return Fail(s);
  if (absl::Status s = WriteMeshPreview(a.out + "/components_standard.png", standard_rows, {}, po);
      !s.ok())
    return Fail(s);
  std::cout << json{{"meshes", m},
                    {"out", a.out},
                    {"compactness_k1",
                     {{"posture_invariant", q_local->compactness.value[0]},
                      {"standard", q_standard->compactness.value[0]}}}}
                   .dump(2)
            << "\n";
  return 0;
}

}  // namespace

Command AddAnalyzeCommand(CLI::App& app) {
  auto a = std::make_shared<AnalyzeArgs>();
  CLI::App* cmd = app.add_subcommand(
      "analyze",
      "posture-invariant shape analysis of a body database: both shape spaces, their compactness, "
      "generalization and specificity (analysis.json, curves and component previews as PNG)");
  cmd->add_option("--database", a->database, "database folder (database.json)")->required();
  cmd->add_option("--out", a->out, "output folder")->required();
  cmd->add_option("--components", a->components, "components k = 1 … K measured, >= 1")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--specificity-samples", a->specificity_samples,
                  "random shapes per k for the specificity, >= 1")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--scale-sources", a->scale_sources,
                  "fast-marching sources of each mesh's mean geodesic distance, >= 1")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--preview-components", a->preview_components,
                  "components drawn at ±3 standard deviations, >= 0")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--seed", a->seed, "random seed (geodesic sources, specificity samples)")
      ->capture_default_str();
  Command c;
  c.app = cmd;
  c.run = [a] { return RunAnalyze(*a); };
  return c;
}

}  // namespace scape::tools
