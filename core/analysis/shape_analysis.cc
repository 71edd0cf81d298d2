#include "core/analysis/shape_analysis.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "core/geometry/mesh_ops.h"
#include "core/util/parallel_for.h"

namespace scape {

Eigen::VectorXd LocalFeature(const LocalOffsets& omega, double scale) {
  const Eigen::Index n = omega.rows();
  Eigen::VectorXd f(3 * n + 1);
  f.head(3 * n) = Eigen::Map<const Eigen::VectorXd>(omega.data(), 3 * n);
  f[3 * n] = scale;
  return f;
}

LocalOffsets FeatureOffsets(const Eigen::VectorXd& feature) {
  const Eigen::Index n = (feature.size() - 1) / 3;
  return Eigen::Map<const LocalOffsets>(feature.data(), n, 3);
}

absl::StatusOr<ShapeFeatures> ComputeShapeFeatures(const LaplaceTopology& topology,
                                                   const std::vector<Vertices>& meshes,
                                                   const std::vector<std::string>& names,
                                                   const FeatureOptions& options) {
  const int m = static_cast<int>(meshes.size());
  const int n = topology.NumVertices();
  const auto name = [&](int i) {
    return i < static_cast<int>(names.size()) ? names[i] : absl::StrCat("mesh ", i);
  };
  if (options.scale_sources < 1 || options.threads < 1)
    return absl::InvalidArgumentError("FeatureOptions: scale_sources and threads must be >= 1");
  if (m < 3)
    return absl::InvalidArgumentError(
        absl::StrCat("a shape analysis needs at least 3 meshes, there are ", m));
  for (int i = 0; i < m; ++i) {
    if (meshes[i].rows() != n)
      return absl::InvalidArgumentError(absl::StrCat(
          name(i), ": ", meshes[i].rows(), " vertices where the others' correspondence has ", n,
          " (the meshes must share one template)"));
    if (!meshes[i].allFinite())
      return absl::InvalidArgumentError(absl::StrCat(name(i), ": a vertex is not finite"));
  }
  if (absl::Status s = CheckClosedManifold({meshes[0], topology.faces}); !s.ok())
    return absl::InvalidArgumentError(absl::StrCat(name(0), ": ", s.message()));
  ShapeFeatures out;
  out.local.resize(m, 3 * n + 1);
  out.standard.resize(m, 3 * n);
  out.scales.resize(m);
  std::vector<absl::Status> status(m);
  ParallelFor(m, options.threads, [&](int i) {
    absl::StatusOr<LocalOffsets> omega = LocalCoordinates(topology, meshes[i]);
    if (!omega.ok()) {
      status[i] = omega.status();
      return;
    }
    absl::StatusOr<MeanGeodesic> scale =
        MeanGeodesicDistance({meshes[i], topology.faces}, options.scale_sources, options.seed);
    if (!scale.ok()) {
      status[i] = scale.status();
      return;
    }
    out.scales[i] = *scale;
    out.local.row(i) = LocalFeature(*omega, scale->mean).transpose();
  });
  for (int i = 0; i < m; ++i)
    if (!status[i].ok())
      return absl::InvalidArgumentError(absl::StrCat(name(i), ": ", status[i].message()));
  absl::StatusOr<std::vector<Vertices>> aligned = GeneralizedProcrustes(meshes);
  if (!aligned.ok()) return aligned.status();
  for (int i = 0; i < m; ++i)
    out.standard.row(i) = Eigen::Map<const Eigen::RowVectorXd>((*aligned)[i].data(), 3 * n);
  return out;
}

absl::StatusOr<double> PostureSpreadRatio(const ShapeSpace& space, const Eigen::MatrixXd& features,
                                          const std::vector<int>& subject, int k) {
  if (static_cast<Eigen::Index>(subject.size()) != features.rows())
    return absl::InvalidArgumentError("posture spread: one subject per feature row");
  k = std::min(k, space.NumComponents());
  std::map<int, std::vector<Eigen::VectorXd>> by_subject;
  for (Eigen::Index i = 0; i < features.rows(); ++i)
    by_subject[subject[i]].push_back(space.Weights(features.row(i).transpose(), k));
  if (by_subject.size() < 2)
    return absl::InvalidArgumentError("posture spread: needs at least two subjects");
  std::vector<Eigen::VectorXd> means;
  double within = 0;
  int rows = 0;
  for (const auto& [s, w] : by_subject) {
    if (w.size() < 2)
      return absl::InvalidArgumentError(
          absl::StrCat("posture spread: subject ", s, " has one posture (needs two or more)"));
    Eigen::VectorXd mean = Eigen::VectorXd::Zero(k);
    for (const Eigen::VectorXd& x : w) mean += x;
    mean /= static_cast<double>(w.size());
    for (const Eigen::VectorXd& x : w) within += (x - mean).squaredNorm();
    rows += static_cast<int>(w.size());
    means.push_back(mean);
  }
  within /= rows;
  Eigen::VectorXd grand = Eigen::VectorXd::Zero(k);
  for (const Eigen::VectorXd& x : means) grand += x;
  grand /= static_cast<double>(means.size());
  double between = 0;
  for (const Eigen::VectorXd& x : means) between += (x - grand).squaredNorm();
  between /= static_cast<double>(means.size());
  if (!(between > 0)) return absl::InvalidArgumentError("posture spread: the subjects agree");
  return within / between;
}

int ComponentsFor(const QualityCurve& compactness, double fraction) {
  for (size_t k = 0; k < compactness.value.size(); ++k)
    if (compactness.value[k] >= fraction) return static_cast<int>(k) + 1;
  return static_cast<int>(compactness.value.size()) + 1;
}

std::vector<int> VertexParts(const Faces& faces, const std::vector<int>& face_part,
                             int num_vertices) {
  std::vector<std::map<int, int>> votes(num_vertices);
  for (Eigen::Index f = 0; f < faces.rows(); ++f)
    for (int c = 0; c < 3; ++c) ++votes[faces(f, c)][face_part[f]];
  std::vector<int> part(num_vertices, -1);
  for (int v = 0; v < num_vertices; ++v) {
    int most = 0;
    for (const auto& [p, count] : votes[v])
      if (count > most) most = count, part[v] = p;
  }
  return part;
}

std::vector<double> PostureChangeDeg(const Vertices& a, const Vertices& b,
                                     const std::vector<int>& vertex_part,
                                     const std::vector<int>& parent) {
  const int parts = static_cast<int>(parent.size());
  std::vector<std::vector<int>> members(parts);
  for (size_t v = 0; v < vertex_part.size(); ++v)
    if (vertex_part[v] >= 0 && vertex_part[v] < parts)
      members[vertex_part[v]].push_back(static_cast<int>(v));
  std::vector<Eigen::Matrix3d> rotation(parts, Eigen::Matrix3d::Identity());
  std::vector<bool> valid(parts, false);
  for (int p = 0; p < parts; ++p) {
    if (members[p].size() < 3) continue;
    valid[p] = true;
    rotation[p] = RigidAlignment(a(members[p], Eigen::all), b(members[p], Eigen::all)).rotation;
  }
  std::vector<double> deg(parts, 0.0);
  for (int p = 0; p < parts; ++p)
    if (parent[p] >= 0 && valid[p] && valid[parent[p]])
      deg[p] = Eigen::AngleAxisd(rotation[p] * rotation[parent[p]].transpose()).angle() * 180.0 /
               std::numbers::pi;
  return deg;
}

absl::StatusOr<SubjectShape> PostureInvariantShape(const LaplaceTopology& topology,
                                                   const std::vector<Vertices>& meshes,
                                                   const Vertices& standard_posture, bool each,
                                                   bool rescale,
                                                   const ReconstructOptions& options) {
  if (meshes.empty()) return absl::InvalidArgumentError("posture-invariant shape: no meshes");
  const int n = topology.NumVertices();
  LocalOffsets mean = LocalOffsets::Zero(n, 3);
  std::vector<LocalOffsets> omegas;
  std::vector<double> scales;
  for (size_t i = 0; i < meshes.size(); ++i) {
    absl::StatusOr<LocalOffsets> omega = LocalCoordinates(topology, meshes[i]);
    if (!omega.ok())
      return absl::InvalidArgumentError(absl::StrCat("mesh ", i, ": ", omega.status().message()));
    double scale = 0;
    if (rescale) {
      absl::StatusOr<MeanGeodesic> g = MeanGeodesicDistance(
          {meshes[i], topology.faces}, options.scale_sources, options.scale_seed);
      if (!g.ok())
        return absl::InvalidArgumentError(absl::StrCat("mesh ", i, ": ", g.status().message()));
      scale = g->mean;
    }
    mean += *omega;
    omegas.push_back(*std::move(omega));
    scales.push_back(scale);
  }
  mean /= static_cast<double>(meshes.size());
  SubjectShape out;
  for (const double s : scales) out.scale += s / static_cast<double>(scales.size());
  ReconstructOptions o = options;
  o.scale = rescale ? out.scale : 0.0;
  absl::StatusOr<ReconstructResult> r = Reconstruct(topology, mean, standard_posture, o);
  if (!r.ok()) return r.status();
  out.vertices = std::move(r->vertices);
  if (each) {
    for (size_t i = 0; i < meshes.size(); ++i) {
      o.scale = rescale ? scales[i] : 0.0;
      absl::StatusOr<ReconstructResult> ri = Reconstruct(topology, omegas[i], standard_posture, o);
      if (!ri.ok()) return ri.status();
      out.each.push_back(std::move(ri->vertices));
    }
  }
  return out;
}

absl::StatusOr<Vertices> ProjectOntoSpace(const ShapeSpace& space, const LaplaceTopology& topology,
                                          const Vertices& mesh, int k, const Vertices& start,
                                          const ReconstructOptions& options) {
  const int n = topology.NumVertices();
  if (space.mean.size() != 3 * n + 1)
    return absl::InvalidArgumentError(absl::StrCat("project: the space has dimension ",
                                                   space.mean.size(), ", a mesh of ", n,
                                                   " vertices has ", 3 * n + 1, " local features"));
  absl::StatusOr<LocalOffsets> omega = LocalCoordinates(topology, mesh);
  if (!omega.ok()) return omega.status();
  absl::StatusOr<MeanGeodesic> scale =
      MeanGeodesicDistance({mesh, topology.faces}, options.scale_sources, options.scale_seed);
  if (!scale.ok()) return scale.status();
  const Eigen::VectorXd projected = space.Project(LocalFeature(*omega, scale->mean), k);
  ReconstructOptions o = options;
  o.scale = std::max(FeatureScale(projected), 0.0);
  absl::StatusOr<ReconstructResult> r = Reconstruct(topology, FeatureOffsets(projected), start, o);
  if (!r.ok()) return r.status();
  return std::move(r->vertices);
}

Eigen::MatrixXd ClassicalMds(const Eigen::MatrixXd& x, int dims) {
  const Eigen::MatrixXd centred = x.rowwise() - x.colwise().mean();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(centred * centred.transpose());
  const Eigen::Index m = x.rows();
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(m, dims);
  for (int d = 0; d < dims && d < m; ++d) {
    const Eigen::Index i = m - 1 - d;
    out.col(d) = eig.eigenvectors().col(i) * std::sqrt(std::max(eig.eigenvalues()[i], 0.0));
  }
  return out;
}

}  // namespace scape
