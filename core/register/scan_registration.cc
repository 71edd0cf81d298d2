#include "core/register/scan_registration.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/body/human_skeleton.h"
#include "core/fit/mesh_registration.h"
#include "core/geometry/mesh_io.h"
#include "core/geometry/mesh_ops.h"
#include "core/util/parallel_for.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

using Vec3 = Eigen::Vector3d;

// Correspondences of a body with the scan: each vertex's closest compatible scan point, off the
// scan's rims and within the outlier threshold (max(2 cm, 3 × the median), at most 20 cm); a vertex
// without one targets itself (which holds it). The fit's residual is the distance to the scan's
// tangent plane there plus a smaller point-to-point term (RegisterToMesh with normals). `score_m`
// is the mean distance with unmatched vertices counted at 5 cm.
struct BodyMatches {
  Vertices target;               // the match, or the vertex itself
  Vertices normals;              // the scan's normal at the match, zero without one
  std::vector<uint8_t> matched;  // a match counted
  double score_m = 0;
  double matched_fraction = 0;
};

BodyMatches MatchBody(const Vertices& body, const Faces& faces, const SurfaceIndex& scan,
                      int threads) {
  constexpr double kMiss = 0.05;
  const int n = static_cast<int>(body.rows());
  const Vertices normals = VertexNormals(TriMesh{body, faces});
  BodyMatches m;
  m.matched.assign(n, 0);
  m.target = body;
  m.normals = Vertices::Zero(n, 3);
  std::vector<double> dist(n, kMiss);
  ParallelFor((n + 255) / 256, threads, [&](int b) {
    for (int i = b * 256; i < std::min(n, (b + 1) * 256); ++i) {
      SurfaceMatch s;
      if (!scan.Closest(body.row(i).transpose(), normals.row(i).transpose(), 0.0, &s)) continue;
      if (s.on_boundary) continue;
      dist[i] = s.distance;
      m.target.row(i) = s.point.transpose();
      m.normals.row(i) = s.normal.transpose();
      m.matched[i] = 1;
    }
  });
  std::vector<double> d;
  for (int i = 0; i < n; ++i)
    if (m.matched[i]) d.push_back(dist[i]);
  double threshold = 0.2;
  if (!d.empty()) {
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    threshold = std::min(threshold, std::max(0.02, 3 * d[d.size() / 2]));
  }
  double sum = 0;
  int count = 0;
  for (int i = 0; i < n; ++i) {
    if (m.matched[i] && dist[i] > threshold) {
      m.matched[i] = 0;
      m.target.row(i) = body.row(i);
      m.normals.row(i).setZero();
      dist[i] = kMiss;
    }
    count += m.matched[i];
    sum += std::min(dist[i], kMiss);
  }
  m.score_m = sum / std::max(n, 1);
  m.matched_fraction = static_cast<double>(count) / std::max(n, 1);
  return m;
}

// How well a body and the scan cover each other: the mean of the body-to-scan score (MatchBody's)
// and the scan-to-body mean distance over a sample of about 3,000 scan points, each capped at
// 5 cm. The second half catches a body that fits one part of the scan and leaves another (an
// arm) uncovered.
double CoverScore(const Vertices& body, const Faces& faces, const SurfaceIndex& scan, int threads) {
  constexpr double kMiss = 0.05;
  const double forward = MatchBody(body, faces, scan, threads).score_m;
  auto body_index = SurfaceIndex::Build(TargetSurface{body, {}, faces}, "body");
  if (!body_index.ok()) return forward;
  const Vertices& points = scan.target().points;
  const int step = std::max<int>(1, static_cast<int>(points.rows()) / 3000);
  const int samples = (static_cast<int>(points.rows()) + step - 1) / step;
  std::vector<double> d(samples, kMiss);
  ParallelFor((samples + 255) / 256, threads, [&](int b) {
    for (int k = b * 256; k < std::min(samples, (b + 1) * 256); ++k)
      d[k] = std::min(kMiss, body_index->Distance(points.row(k * step).transpose()));
  });
  double sum = 0;
  for (double x : d) sum += x;
  return 0.5 * (forward + sum / std::max(samples, 1));
}

absl::Status Synthesize(const Synthesizer& synth, const BodyParams& p, Vertices* out) {
  BodyMesh body;
  SCAPE_RETURN_IF_ERROR(synth.Synthesize(p, &body));
  *out = std::move(body.vertices);
  return absl::OkStatus();
}

}  // namespace

std::vector<int> SpreadVertices(const Vertices& v, int count) {
  std::vector<int> chosen;
  if (count <= 0 || v.rows() == 0) return chosen;
  chosen.push_back(0);
  Eigen::VectorXd d = (v.rowwise() - v.row(0)).rowwise().norm();
  while (static_cast<int>(chosen.size()) < std::min<int>(count, static_cast<int>(v.rows()))) {
    int far = 0;
    d.maxCoeff(&far);
    chosen.push_back(far);
    d = d.cwiseMin((v.rowwise() - v.row(far)).rowwise().norm());
  }
  return chosen;
}

absl::StatusOr<Eigen::Matrix3d> ScanRotation(const std::string& up) {
  // Columns: where the file's x, y, z go. Up onto +Z; the axis after it (cyclically) onto +X.
  const std::string axes = "xyz";
  if (up.empty() || up.size() > 2 || (up.size() == 2 && up[0] != '-') ||
      axes.find(up.back()) == std::string::npos)
    return absl::InvalidArgumentError(
        absl::StrCat("up axis '", up, "': expected x, y, z, -x, -y or -z"));
  const int u = static_cast<int>(axes.find(up.back()));
  const double sign = up.size() == 2 ? -1.0 : 1.0;
  Eigen::Matrix3d to_model = Eigen::Matrix3d::Zero();  // rows: model x, y, z in file axes
  to_model(2, u) = sign;
  to_model(0, (u + 1) % 3) = 1;
  to_model.row(1) = to_model.row(2).cross(to_model.row(0));
  return to_model;
}

absl::StatusOr<TargetSurface> ReadScan(const std::string& path, const ScanReadOptions& options) {
  SCAPE_ASSIGN_OR_RETURN(const Eigen::Matrix3d rotation, ScanRotation(options.up));
  if (!(options.unit_m >= 0) || !std::isfinite(options.unit_m))
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": unit ", options.unit_m, " must be >= 0 (0: metres, checked)"));
  SCAPE_ASSIGN_OR_RETURN(TriMesh mesh, ReadMesh(path));
  if (mesh.NumFaces() == 0)
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": ", mesh.NumVertices(),
        " points and no faces: a scan needs faces (point normals are not read); mesh it first"));
  for (int i = 0; i < mesh.NumVertices(); ++i)
    if (!mesh.vertices.row(i).allFinite())
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": vertex ", i, " has a non-finite coordinate"));
  const double unit = options.unit_m > 0 ? options.unit_m : 1.0;
  mesh.vertices = (unit * mesh.vertices * rotation.transpose()).eval();
  const double extent = mesh.vertices.col(2).maxCoeff() - mesh.vertices.col(2).minCoeff();
  if (options.unit_m == 0 && (extent < 0.3 || extent > 2.6))
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": the scan spans ", extent, " units along its up axis (", options.up,
        "), not a body in metres (0.3–2.6 m); give its unit (e.g. mm) or its up axis"));
  return TargetSurface{std::move(mesh.vertices), {}, std::move(mesh.faces)};
}

absl::StatusOr<std::vector<RegistrationMarker>> ReadLandmarks(const std::string& path,
                                                              int source_vertices,
                                                              const TargetSurface& scan,
                                                              const Eigen::Matrix3d& rotation,
                                                              double unit_m) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open the landmark file"));
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not JSON: ", e.what()));
  }
  if (!j.is_object() || !j.contains("landmarks") || !j["landmarks"].is_array())
    return absl::InvalidArgumentError(absl::StrCat(path, ": expected {\"landmarks\": [...]}"));
  const double unit = unit_m > 0 ? unit_m : 1.0;
  std::vector<RegistrationMarker> out;
  const nlohmann::json& list = j["landmarks"];
  for (size_t k = 0; k < list.size(); ++k) {
    const nlohmann::json& e = list[k];
    const std::string where = absl::StrCat(path, ": landmark ", k);
    if (!e.is_object() || !e.contains("source_vertex") || !e["source_vertex"].is_number_integer())
      return absl::InvalidArgumentError(absl::StrCat(where, ": needs an integer source_vertex"));
    RegistrationMarker m;
    const int64_t source = e["source_vertex"].get<int64_t>();
    if (source < 0 || source >= source_vertices)
      return absl::InvalidArgumentError(absl::StrCat(
          where, ": source_vertex ", source, " outside the model's [0, ", source_vertices, ")"));
    m.source_vertex = static_cast<int>(source);
    if (e.contains("target_vertex")) {
      if (!e["target_vertex"].is_number_integer())
        return absl::InvalidArgumentError(absl::StrCat(where, ": target_vertex is not an integer"));
      const int64_t t = e["target_vertex"].get<int64_t>();
      if (t < 0 || t >= scan.points.rows())
        return absl::InvalidArgumentError(absl::StrCat(
            where, ": target_vertex ", t, " outside the scan's [0, ", scan.points.rows(), ")"));
      m.target = scan.points.row(static_cast<Eigen::Index>(t)).transpose();  // the model's frame
    } else if (e.contains("target_point") && e["target_point"].is_array() &&
               e["target_point"].size() == 3) {
      for (int c = 0; c < 3; ++c) {
        if (!e["target_point"][c].is_number())
          return absl::InvalidArgumentError(absl::StrCat(where, ": target_point is not 3 numbers"));
        m.target[c] = e["target_point"][c].get<double>();
      }
      if (!m.target.allFinite())
        return absl::InvalidArgumentError(absl::StrCat(where, ": non-finite target_point"));
      m.target = unit * rotation * m.target;
    } else {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": needs target_point [x, y, z] or target_vertex"));
    }
    out.push_back(m);
  }
  return out;
}

absl::Status ScanRegistrationOptions::Validate() const {
  if (betas < 0) return absl::InvalidArgumentError("betas must be >= 0");
  if (headings < 1) return absl::InvalidArgumentError("headings must be >= 1");
  if (rounds < 1) return absl::InvalidArgumentError("rounds must be >= 1");
  if (lm_iterations < 1) return absl::InvalidArgumentError("lm_iterations must be >= 1");
  if (markers < 0) return absl::InvalidArgumentError("markers must be >= 0");
  if (threads < 1) return absl::InvalidArgumentError("threads must be >= 1");
  return nonrigid.Validate();
}

absl::StatusOr<ScanRegistrationResult> RegisterScan(
    const Synthesizer& synth, const SurfaceIndex& scan,
    const std::vector<RegistrationMarker>& landmarks, const ScanRegistrationOptions& options) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  const ScapeModel& model = synth.model();
  const Faces& faces = model.template_mesh.faces;
  const int n = model.NumVertices();
  for (size_t l = 0; l < landmarks.size(); ++l)
    if (landmarks[l].source_vertex < 0 || landmarks[l].source_vertex >= n)
      return absl::InvalidArgumentError(absl::StrCat("landmark ", l, ": source vertex ",
                                                     landmarks[l].source_vertex,
                                                     " outside the model's [0, ", n, ")"));
  ForkJoinTeam pool(options.threads);
  const Vec3 scan_centre = scan.target().points.colwise().mean().transpose();

  // One round of the model fit: match, then a few Levenberg–Marquardt steps towards the matches.
  const auto round = [&](const BodyParams& p, int betas,
                         BodyMatches* matches) -> absl::StatusOr<BodyParams> {
    Vertices body;
    SCAPE_RETURN_IF_ERROR(Synthesize(synth, p, &body));
    *matches = MatchBody(body, faces, scan, options.threads);
    MeshRegistrationOptions ro;
    ro.betas = betas;
    ro.iterations = options.lm_iterations;
    ro.threads = options.threads;
    SCAPE_ASSIGN_OR_RETURN(MeshRegistrationResult r,
                           RegisterToMesh(synth, matches->target, p, ro, &pool, &matches->normals));
    return r.params;
  };

  // Starts: the rest pose and, for a human skeleton, the relaxed one (arms hanging) and the one
  // halfway between (an A-pose from a T-pose rest), each turned to `headings` headings about +Z
  // and moved onto the scan's centroid, scored as they stand by CoverScore; the best `kRefined`
  // get two rounds without shape, and the best of those by CoverScore goes on.
  constexpr int kRefined = 4;
  const SkeletonAnatomy anatomy = HumanAnatomy(model.skeleton);
  std::vector<Eigen::VectorXd> postures{Eigen::VectorXd::Zero(model.skeleton.NumPoseDofs())};
  if (anatomy.relaxed_pose.size() == model.skeleton.NumPoseDofs() &&
      !anatomy.relaxed_pose.isZero()) {
    postures.push_back(0.5 * anatomy.relaxed_pose);
    postures.push_back(anatomy.relaxed_pose);
  }
  struct Start {
    BodyParams params;
    double heading = 0, score = 0;
  };
  std::vector<Start> starts;
  for (const Eigen::VectorXd& posture : postures)
    for (int h = 0; h < options.headings; ++h) {
      Start st;
      st.params.body_pose = posture;
      st.heading = 2 * std::numbers::pi * h / options.headings;
      st.params.global_orient = Vec3(0, 0, st.heading);
      Vertices body;
      SCAPE_RETURN_IF_ERROR(Synthesize(synth, st.params, &body));
      st.params.transl = scan_centre - body.colwise().mean().transpose();
      body.rowwise() += st.params.transl.transpose();
      st.score = CoverScore(body, faces, scan, options.threads);
      starts.push_back(std::move(st));
    }
  std::sort(starts.begin(), starts.end(),
            [](const Start& x, const Start& y) { return x.score < y.score; });
  starts.resize(std::min<size_t>(starts.size(), kRefined));
  ScanRegistrationResult result;
  BodyParams best;
  double best_score = std::numeric_limits<double>::infinity();
  for (Start& st : starts) {
    BodyMatches m;
    for (int k = 0; k < 2; ++k) {
      SCAPE_ASSIGN_OR_RETURN(st.params, round(st.params, 0, &m));
    }
    Vertices body;
    SCAPE_RETURN_IF_ERROR(Synthesize(synth, st.params, &body));
    const double score = CoverScore(body, faces, scan, options.threads);
    if (score < best_score) {
      best_score = score;
      best = st.params;
      result.heading_rad = st.heading;
    }
  }
  BodyMatches m;
  for (int k = 0; k < options.rounds; ++k) {
    SCAPE_ASSIGN_OR_RETURN(best, round(best, options.betas, &m));
  }
  SCAPE_RETURN_IF_ERROR(Synthesize(synth, best, &result.model_fit));
  m = MatchBody(result.model_fit, faces, scan, options.threads);
  if (m.matched_fraction < 0.05)
    return absl::InvalidArgumentError(absl::StrCat(
        "the scan and the model do not overlap: ", 100 * m.matched_fraction,
        "% of the model's vertices find a scan point nearby (is the unit or the up axis wrong?)"));
  result.params = best;
  {
    double s = 0;
    int c = 0;
    for (int i = 0; i < n; ++i)
      if (m.matched[i]) {
        s += (m.target.row(i) - result.model_fit.row(i)).squaredNorm();
        ++c;
      }
    result.model_fit_rms_m = std::sqrt(s / std::max(c, 1));
  }

  // Markers: the given landmarks, or the fitted body's spread vertices on their scan matches.
  if (!landmarks.empty()) {
    result.markers = landmarks;
  } else {
    for (int v : SpreadVertices(model.template_mesh.vertices, options.markers))
      if (m.matched[v]) result.markers.push_back({v, m.target.row(v).transpose()});
  }
  NonrigidOptions no = options.nonrigid;
  no.threads = options.threads;
  SCAPE_ASSIGN_OR_RETURN(result.registration, RegisterNonrigid(TriMesh{result.model_fit, faces},
                                                               scan, result.markers, no));
  return result;
}

}  // namespace scape
