#include "tools/analysis_report.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/geometry/mesh_preview.h"
#include "core/util/json.h"
#include "core/util/log.h"
#include "tools/command.h"

namespace scape::tools {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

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

// A scatter of 2D points (rows of xy) with one colour each, into `panel` of `img`.
void DrawScatter(cv::Mat& img, const cv::Rect& panel, const std::string& title,
                 const Eigen::MatrixXd& xy, const std::vector<cv::Scalar>& colour,
                 const std::vector<bool>& on_top) {
  cv::rectangle(img, panel, cv::Scalar(0, 0, 0), 1);
  cv::putText(img, title, {panel.x + 6, panel.y + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
              cv::Scalar(0, 0, 0));
  const Eigen::Vector2d lo = xy.colwise().minCoeff().transpose(),
                        hi = xy.colwise().maxCoeff().transpose();
  const double span = std::max((hi - lo).maxCoeff(), 1e-12);
  const auto at = [&](Eigen::Index i) {
    const Eigen::Vector2d u = (xy.row(i).transpose() - 0.5 * (lo + hi)) / span;
    return cv::Point(static_cast<int>(panel.x + panel.width * (0.5 + 0.85 * u.x())),
                     static_cast<int>(panel.y + 14 + (panel.height - 14) * (0.5 - 0.85 * u.y())));
  };
  for (const bool top : {false, true})
    for (Eigen::Index i = 0; i < xy.rows(); ++i)
      if (on_top[i] == top) cv::circle(img, at(i), top ? 4 : 3, colour[i], cv::FILLED, cv::LINE_AA);
}

}  // namespace

absl::StatusOr<DatabaseAnalysis> AnalyzeDatabase(const Database& db, const std::string& name,
                                                 const AnalysisOptions& a,
                                                 const std::string& out_dir) {
  const int m = static_cast<int>(db.meshes.size());
  if (m < 3)
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": a shape analysis needs at least 3 meshes, the database has ", m));
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat(out_dir, ": ", ec.message()));
  const Faces& faces = db.template_mesh.faces;
  const int nv = db.template_mesh.NumVertices();
  absl::StatusOr<LaplaceTopology> topology = LaplaceTopology::Create(faces, nv);
  if (!topology.ok()) return topology.status();
  std::vector<Vertices> meshes;
  std::vector<std::string> names;
  std::map<std::string, int> subject_index;
  DatabaseAnalysis out;
  for (const DatabaseMesh& mesh : db.meshes) {
    meshes.push_back(mesh.vertices);
    names.push_back(absl::StrCat(name, "/", mesh.file));
    out.subject.push_back(
        subject_index.emplace(mesh.subject, static_cast<int>(subject_index.size())).first->second);
  }
  const auto t0 = std::chrono::steady_clock::now();
  FeatureOptions fo;
  fo.scale_sources = a.scale_sources;
  fo.seed = a.seed;
  absl::StatusOr<ShapeFeatures> features = ComputeShapeFeatures(*topology, meshes, names, fo);
  if (!features.ok()) return features.status();
  out.topology = *std::move(topology);
  out.features = *std::move(features);
  const Eigen::MatrixXd& local = out.features.local;
  const Eigen::MatrixXd& standard = out.features.standard;
  CoreLog().info("analyze: {} meshes of {} vertices: features in {:.1f} s; measuring both spaces",
                 m, nv, Seconds(t0));
  if (a.components > m - 2)
    CoreLog().warn(
        "analyze: {} meshes measure at most {} components (a left-out space holds m - 2)", m,
        m - 2);
  QualityOptions qo;
  qo.max_components = a.components;
  qo.specificity_samples = a.specificity_samples;
  qo.seed = a.seed;
  absl::StatusOr<ShapeSpaceQuality> q_local = MeasureQuality(local, RootMeanSquareDistance, qo);
  if (!q_local.ok()) return q_local.status();
  absl::StatusOr<ShapeSpaceQuality> q_standard = MeasureQuality(standard, MeanVertexDistance, qo);
  if (!q_standard.ok()) return q_standard.status();
  absl::StatusOr<ShapeSpace> s_local = LearnShapeSpace(local, a.components);
  if (!s_local.ok()) return s_local.status();
  absl::StatusOr<ShapeSpace> s_standard = LearnShapeSpace(standard, a.components);
  if (!s_standard.ok()) return s_standard.status();
  out.local = *std::move(s_local);
  out.standard = *std::move(s_standard);
  out.local_quality = *std::move(q_local);
  out.standard_quality = *std::move(q_standard);
  CoreLog().info("analyze: both spaces and their quality at {:.1f} s", Seconds(t0));

  // Components at ±3 standard deviations: the bodies, and the largest joint angle between each
  // component's two bodies (a component that only changes shape moves no joint).
  std::vector<int> parent;
  for (const Joint& j : db.joints) parent.push_back(j.parent);
  const std::vector<int> vertex_part = VertexParts(faces, db.face_part, nv);
  const int k =
      std::min({a.preview_components, out.local.NumComponents(), out.standard.NumComponents()});
  std::vector<TriMesh> local_rows, standard_rows;
  json posture_change = {{"posture_invariant", json::array()}, {"standard", json::array()}};
  for (int c = -1; c < k; ++c) {
    for (const double sign : {-3.0, 3.0}) {
      if (c < 0 && sign > 0) continue;  // the mean once
      Eigen::VectorXd w = Eigen::VectorXd::Zero(std::max(c + 1, 1));
      if (c >= 0) w[c] = sign;
      const Eigen::VectorXd lf = out.local.FromWeights(w);
      ReconstructOptions ro;
      ro.lbfgs_iterations = 50;
      // A component at −3σ can take the scale below 0; the answer then keeps its own size.
      ro.scale = std::max(FeatureScale(lf), 0.0);
      if (!(FeatureScale(lf) > 0))
        CoreLog().warn("analyze: component {} at {:+.0f} sigma has scale {:.3f} m; not rescaled",
                       c + 1, sign, FeatureScale(lf));
      ro.scale_sources = a.scale_sources;
      ro.scale_seed = a.seed;
      absl::StatusOr<ReconstructResult> r =
          Reconstruct(out.topology, FeatureOffsets(lf), db.template_mesh.vertices, ro);
      if (!r.ok()) return r.status();
      local_rows.push_back({r->vertices, faces});
      const Eigen::VectorXd sf = out.standard.FromWeights(w);
      standard_rows.push_back({Eigen::Map<const Vertices>(sf.data(), nv, 3), faces});
    }
    if (c < 0) continue;
    const size_t minus = local_rows.size() - 2, plus = local_rows.size() - 1;
    for (const auto& [key, rows] :
         {std::pair{"posture_invariant", &local_rows}, std::pair{"standard", &standard_rows}}) {
      const std::vector<double> deg =
          PostureChangeDeg((*rows)[minus].vertices, (*rows)[plus].vertices, vertex_part, parent);
      const auto worst = std::max_element(deg.begin(), deg.end());
      posture_change[key].push_back({{"component", c + 1},
                                     {"largest_joint_angle_deg", *worst},
                                     {"joint", db.joints[worst - deg.begin()].name}});
    }
  }
  PreviewOptions po;
  po.view_width = 160;
  po.view_height = 240;
  po.view_angles_deg = {0, 90};
  if (absl::Status s =
          WriteMeshPreview(out_dir + "/components_posture_invariant.png", local_rows, {}, po);
      !s.ok())
    return s;
  if (absl::Status s =
          WriteMeshPreview(out_dir + "/components_standard.png", standard_rows, {}, po);
      !s.ok())
    return s;

  CoreLog().info("analyze: component previews at {:.1f} s", Seconds(t0));
  // Posture spread, where subjects appear in several postures.
  std::vector<int> count(subject_index.size(), 0);
  for (const int s : out.subject) ++count[s];
  json spread = nullptr;
  if (subject_index.size() >= 2 && *std::min_element(count.begin(), count.end()) >= 2) {
    absl::StatusOr<double> r_local = PostureSpreadRatio(out.local, local, out.subject, 10);
    absl::StatusOr<double> r_standard = PostureSpreadRatio(out.standard, standard, out.subject, 10);
    if (!r_local.ok()) return r_local.status();
    if (!r_standard.ok()) return r_standard.status();
    spread = {{"posture_invariant", *r_local}, {"standard", *r_standard}};
  }

  // The seed's Fig. 4: the vertices within 8 cm of the right elbow.
  int elbow = -1;
  for (size_t j = 0; j < db.joints.size(); ++j)
    if (db.joints[j].name == "r_forearm") elbow = static_cast<int>(j);
  if (elbow >= 0) {
    std::vector<int> region;
    for (int v = 0; v < nv; ++v)
      if ((db.template_mesh.vertices.row(v).transpose() - db.joints[elbow].rest_position).norm() <
          0.08)
        region.push_back(v);
    if (region.size() >= 3) {
      Eigen::MatrixXd l(m, 3 * region.size()), s(m, 3 * region.size());
      for (int i = 0; i < m; ++i)
        for (size_t r = 0; r < region.size(); ++r)
          for (int d = 0; d < 3; ++d) {
            l(i, 3 * r + d) = local(i, 3 * region[r] + d);
            s(i, 3 * r + d) = standard(i, 3 * region[r] + d);
          }
      const int highlight =
          static_cast<int>(std::max_element(count.begin(), count.end()) - count.begin());
      std::vector<cv::Scalar> colour(m);
      std::vector<bool> on_top(m);
      for (int i = 0; i < m; ++i) {
        on_top[i] = out.subject[i] == highlight;
        colour[i] = on_top[i] ? cv::Scalar(40, 40, 220) : cv::Scalar(170, 150, 130);
      }
      cv::Mat img(420, 840, CV_8UC3, cv::Scalar(255, 255, 255));
      DrawScatter(img, {10, 10, 405, 380}, "local coordinates around the right elbow (MDS)",
                  ClassicalMds(l), colour, on_top);
      DrawScatter(img, {425, 10, 405, 380}, "aligned vertex positions (MDS)", ClassicalMds(s),
                  colour, on_top);
      cv::putText(img,
                  absl::StrCat("red: ", count[highlight], " meshes of one subject; grey: the ",
                               m - count[highlight], " others"),
                  {10, 410}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0));
      if (!cv::imwrite(out_dir + "/mds_elbow.png", img))
        return absl::InternalError(absl::StrCat(out_dir, "/mds_elbow.png: cannot write"));
    }
  }

  json scales = json::array();
  for (int i = 0; i < m; ++i)
    scales.push_back({{"mesh", db.meshes[i].file},
                      {"scale_m", out.features.scales[i].mean},
                      {"standard_error_m", out.features.scales[i].standard_error}});
  const auto space_json = [](const ShapeSpace& s, const ShapeSpaceQuality& q,
                             const std::string& distance) {
    return json{{"variances", JsonArray(s.variances)},
                {"total_variance", s.total_variance},
                {"distance", distance},
                {"components_95", ComponentsFor(q.compactness, 0.95)},
                {"compactness", CurveJson(q.compactness)},
                {"generalization", CurveJson(q.generalization)},
                {"specificity", CurveJson(q.specificity)}};
  };
  out.report = {
      {"database", name},
      {"meshes", m},
      {"subjects", subject_index.size()},
      {"vertices", nv},
      {"posture_invariant",
       space_json(out.local, out.local_quality,
                  "root mean square of the local coordinates' differences, metres")},
      {"standard", space_json(out.standard, out.standard_quality, "mean vertex distance, metres")},
      {"posture_spread_ratio", spread},
      {"component_posture_change", posture_change},
      {"scales", scales}};
  if (absl::Status s = WriteJsonFile(out_dir + "/analysis.json", out.report); !s.ok()) return s;
  // The spaces' distances differ in kind, so generalization and specificity are drawn relative
  // to each curve's value at k = 1 (analysis.json has them as measured).
  const auto relative = [](const QualityCurve& c) {
    QualityCurve r = c;
    const double first = c.value.empty() || !(c.value[0] > 0) ? 1.0 : c.value[0];
    for (size_t i = 0; i < c.value.size(); ++i) {
      r.value[i] /= first;
      r.standard_error[i] /= first;
    }
    return r;
  };
  const QualityCurve g_local = relative(out.local_quality.generalization),
                     g_standard = relative(out.standard_quality.generalization),
                     s_local_rel = relative(out.local_quality.specificity),
                     s_standard_rel = relative(out.standard_quality.specificity);
  const cv::Scalar red(40, 40, 200), blue(200, 90, 30);
  for (const auto& [chart, unit, lq, sq] :
       std::vector<std::tuple<std::string, std::string, const QualityCurve*, const QualityCurve*>>{
           {"compactness", "fraction of the variance", &out.local_quality.compactness,
            &out.standard_quality.compactness},
           {"generalization", "relative to k = 1", &g_local, &g_standard},
           {"specificity", "relative to k = 1", &s_local_rel, &s_standard_rel}}) {
    if (absl::Status s = WriteChart(out_dir + "/" + chart + ".png", chart, unit,
                                    {{"posture-invariant", lq, red}, {"standard PCA", sq, blue}});
        !s.ok())
      return s;
  }
  return out;
}

}  // namespace scape::tools
