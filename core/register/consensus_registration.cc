#include "core/register/consensus_registration.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <numeric>

#include <nanoflann.hpp>

#include "absl/strings/str_cat.h"
#include "core/geometry/level_of_detail.h"
#include "core/geometry/mesh_ops.h"
#include "core/register/surface_index.h"
#include "core/util/parallel_for.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

using Vec3 = Eigen::Vector3d;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

double SecondsSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// nanoflann's view of the super vertices (#M by 3·P, row-major).
struct SuperAdaptor {
  const RowMatrix* points;
  size_t kdtree_get_point_count() const { return static_cast<size_t>(points->rows()); }
  double kdtree_get_pt(size_t i, size_t d) const {
    return (*points)(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(d));
  }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};
using SuperTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, SuperAdaptor>,
                                        SuperAdaptor, -1, uint32_t>;

absl::Status CheckSet(const ScanSet& set, const char* what) {
  if (set.scans.empty()) return absl::InvalidArgumentError(absl::StrCat(what, ": no scans"));
  if (set.faces.rows() == 0) return absl::InvalidArgumentError(absl::StrCat(what, ": no faces"));
  const Eigen::Index n = set.scans[0].rows();
  if (set.faces.maxCoeff() >= n || set.faces.minCoeff() < 0)
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": a face index is outside the scans' ", n, " vertices"));
  for (size_t s = 0; s < set.scans.size(); ++s) {
    if (set.scans[s].rows() != n)
      return absl::InvalidArgumentError(absl::StrCat(what, " scan ", s, ": ", set.scans[s].rows(),
                                                     " vertices, not ", n,
                                                     " (not in inner correspondence)"));
    if (!set.scans[s].allFinite())
      return absl::InvalidArgumentError(
          absl::StrCat(what, " scan ", s, ": non-finite coordinates"));
  }
  return absl::OkStatus();
}

Eigen::VectorXd MarkerFeature(const Vertices& markers) {
  const Vertices c = markers.rowwise() - markers.colwise().mean();
  return Eigen::Map<const Eigen::VectorXd>(c.data(), c.size());
}

}  // namespace

Vertices SurfacePoints::On(const Vertices& scan, const Faces& faces) const {
  Vertices out(face.size(), 3);
  for (size_t i = 0; i < face.size(); ++i) {
    const int f = face[i];
    out.row(i) = barycentric(i, 0) * scan.row(faces(f, 0)) +
                 barycentric(i, 1) * scan.row(faces(f, 1)) +
                 barycentric(i, 2) * scan.row(faces(f, 2));
  }
  return out;
}

absl::Status ConsensusOptions::Validate() const {
  SCAPE_RETURN_IF_ERROR(registration.Validate());
  if (!(portion > 0 && portion <= 1))
    return absl::InvalidArgumentError(absl::StrCat("portion ", portion, " must be in (0, 1]"));
  if (!(sigma_m >= 0)) return absl::InvalidArgumentError("sigma_m must be >= 0");
  if (neighbours < 1 || neighbours > 32)
    return absl::InvalidArgumentError("neighbours must be in [1, 32]");
  return absl::OkStatus();
}

absl::StatusOr<ConsensusResult> RegisterWithConsensus(const ScanSet& sources,
                                                      const ScanSet& targets,
                                                      const std::vector<int>& marker_vertices,
                                                      const std::vector<Vertices>& target_markers,
                                                      const ConsensusOptions& options) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  SCAPE_RETURN_IF_ERROR(CheckSet(sources, "source database"));
  SCAPE_RETURN_IF_ERROR(CheckSet(targets, "target database"));
  const int nv = static_cast<int>(sources.scans[0].rows());
  const int nt = static_cast<int>(targets.scans.size());
  const int L = static_cast<int>(marker_vertices.size());
  for (int l = 0; l < L; ++l)
    if (marker_vertices[l] < 0 || marker_vertices[l] >= nv)
      return absl::InvalidArgumentError(absl::StrCat("marker ", l, ": source vertex ",
                                                     marker_vertices[l], " outside [0, ", nv, ")"));
  if (static_cast<int>(target_markers.size()) != nt)
    return absl::InvalidArgumentError(
        absl::StrCat(target_markers.size(), " target marker sets for ", nt, " targets"));
  for (int t = 0; t < nt; ++t)
    if (target_markers[t].rows() != L || !target_markers[t].allFinite())
      return absl::InvalidArgumentError(absl::StrCat("target ", t, ": ", target_markers[t].rows(),
                                                     " marker points (need ", L, " finite ones)"));
  const int threads = options.registration.threads;
  const std::vector<RegistrationStage> stages =
      options.registration.stages.empty() ? SeedSchedule() : options.registration.stages;

  // 1. κ(t) by marker vectors.
  ConsensusResult out;
  std::vector<Eigen::VectorXd> source_features;
  for (const Vertices& s : sources.scans) {
    Vertices m(L, 3);
    for (int l = 0; l < L; ++l) m.row(l) = s.row(marker_vertices[l]);
    source_features.push_back(MarkerFeature(m));
  }
  for (int t = 0; t < nt; ++t) {
    const Eigen::VectorXd f = MarkerFeature(target_markers[t]);
    int best = 0;
    for (int s = 1; s < static_cast<int>(sources.scans.size()); ++s)
      if ((source_features[s] - f).norm() < (source_features[best] - f).norm()) best = s;
    out.kappa.push_back(best);
    out.kappa_distance_m.push_back((source_features[best] - f).norm());
  }
  const auto markers_of = [&](int t) {
    std::vector<RegistrationMarker> m;
    for (int l = 0; l < L; ++l)
      m.push_back({marker_vertices[l], target_markers[t].row(l).transpose()});
    return m;
  };

  // 2. Rough pairwise registrations and their correspondences.
  const auto t_pairwise = std::chrono::steady_clock::now();
  std::vector<std::unique_ptr<SurfaceIndex>> index(nt);
  std::vector<Vertices> registered(nt);
  double edge_sum = 0;
  for (int t = 0; t < nt; ++t) {
    SCAPE_ASSIGN_OR_RETURN(SurfaceIndex ix,
                           SurfaceIndex::Build(TargetSurface{targets.scans[t], {}, targets.faces},
                                               absl::StrCat("target scan ", t)));
    index[t] = std::make_unique<SurfaceIndex>(std::move(ix));
    edge_sum += index[t]->resolution();
    SCAPE_ASSIGN_OR_RETURN(NonrigidResult r,
                           RegisterNonrigid(TriMesh{sources.scans[out.kappa[t]], sources.faces},
                                            *index[t], markers_of(t), options.registration));
    registered[t] = std::move(r.vertices);
    SurfacePoints c;
    c.face.assign(nv, 0);
    c.barycentric.resize(nv, 3);
    ParallelFor((nv + 255) / 256, threads, [&](int b) {
      for (int i = b * 256; i < std::min(nv, (b + 1) * 256); ++i) {
        SurfaceMatch m;
        index[t]->Closest(registered[t].row(i).transpose(), Vec3::UnitZ(), -2.0, &m, 16);
        c.face[i] = std::max(m.face, 0);
        c.barycentric.row(i) = m.barycentric.transpose();
      }
    });
    out.pairwise.push_back(std::move(c));
    if (options.progress) options.progress("pairwise registrations", (t + 1.0) / nt);
  }
  out.pairwise_seconds = SecondsSince(t_pairwise);
  const auto t_joint = std::chrono::steady_clock::now();

  // 3. Impact factors ω_i^t (Eq. 7) of the used pairs, normalized per vertex in the log domain
  // (exp(−(ē_t² − min_u ē_u²)/2σ²): the best pair has ω = 1 even where every ē is large).
  const double sigma = options.sigma_m > 0 ? options.sigma_m : edge_sum / nt;
  if (!(sigma > 0))
    return absl::InvalidArgumentError("target database: its scans have no extent (resolution 0)");
  // The pairs of the joint fit: the best `portion` by κ distance.
  std::vector<int> order(nt);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return out.kappa_distance_m[a] < out.kappa_distance_m[b]; });
  const int used = std::max(1, static_cast<int>(std::ceil(options.portion * nt - 1e-9)));
  out.used.assign(order.begin(), order.begin() + used);
  std::sort(out.used.begin(), out.used.end());
  // ē_i^t: the mean distance between pair t's correspondent carried to each other target u and
  // pair u's registered vertex i (0 with a single target).
  Eigen::MatrixXd mean_error = Eigen::MatrixXd::Zero(nv, nt);
  if (nt > 1)
    for (int t : out.used) {
      for (int u = 0; u < nt; ++u) {
        if (u == t) continue;
        const Vertices carried = out.pairwise[t].On(targets.scans[u], targets.faces);
        mean_error.col(t) += (carried - registered[u]).rowwise().norm();
      }
      mean_error.col(t) /= nt - 1;
    }
  out.omega = Eigen::MatrixXd::Zero(nv, nt);
  for (int i = 0; i < nv; ++i) {
    double least = std::numeric_limits<double>::infinity();
    for (int t : out.used) least = std::min(least, mean_error(i, t) * mean_error(i, t));
    for (int t : out.used)
      out.omega(i, t) =
          std::exp(-(mean_error(i, t) * mean_error(i, t) - least) / (2 * sigma * sigma));
  }

  // 4. The joint fit. The super surface: per target vertex, its positions in the used targets.
  const int P = used, D = 3 * P;
  const int nm = static_cast<int>(targets.scans[0].rows());
  RowMatrix super(nm, D);
  for (int p = 0; p < P; ++p) super.middleCols(3 * p, 3) = targets.scans[out.used[p]];
  const SuperAdaptor adaptor{&super};
  SuperTree tree(D, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  const std::vector<std::vector<int>> vertex_faces = VertexFaces(targets.faces, nm);

  std::vector<LaplacianDeformer> deformers;
  for (int p = 0; p < P; ++p) {
    SCAPE_ASSIGN_OR_RETURN(
        LaplacianDeformer d,
        LaplacianDeformer::Create(TriMesh{sources.scans[out.kappa[out.used[p]]], sources.faces},
                                  markers_of(out.used[p]), threads));
    d.SetVertices(MarkerAligned(sources.scans[out.kappa[out.used[p]]], markers_of(out.used[p])));
    deformers.push_back(std::move(d));
  }
  out.consensus.face.assign(nv, 0);
  out.consensus.barycentric = Vertices::Zero(nv, 3);
  std::vector<Vertices> closest(P, Vertices::Zero(nv, 3));
  std::vector<Eigen::VectorXd> weight(P, Eigen::VectorXd::Zero(nv));
  const int k = options.neighbours;
  // The shared correspondence of the deformers' current vertices, and each pair's targets and
  // weights (ω, and 0 beyond the pair's outlier threshold).
  const auto update = [&] {
    ParallelFor((nv + 255) / 256, threads, [&](int b) {
      Eigen::VectorXd q(D), sw(D);
      uint32_t idx[32];
      double d2[32];
      for (int i = b * 256; i < std::min(nv, (b + 1) * 256); ++i) {
        for (int p = 0; p < P; ++p) {
          q.segment<3>(3 * p) = deformers[p].vertices().row(i).transpose();
          sw.segment<3>(3 * p).setConstant(std::sqrt(std::max(out.omega(i, out.used[p]), 1e-6)));
        }
        const int found = static_cast<int>(tree.knnSearch(q.data(), k, idx, d2));
        double best = std::numeric_limits<double>::infinity();
        const Eigen::VectorXd qw = q.cwiseProduct(sw);
        for (int j = 0; j < found; ++j)
          for (int f : vertex_faces[idx[j]]) {
            Vec3 bary;
            const Eigen::VectorXd a = super.row(targets.faces(f, 0)).transpose().cwiseProduct(sw);
            const Eigen::VectorXd bb = super.row(targets.faces(f, 1)).transpose().cwiseProduct(sw);
            const Eigen::VectorXd c = super.row(targets.faces(f, 2)).transpose().cwiseProduct(sw);
            const double dist =
                (ClosestPointOnTriangleN<Eigen::VectorXd>(qw, a, bb, c, &bary) - qw).squaredNorm();
            if (dist < best) {
              best = dist;
              out.consensus.face[i] = f;
              out.consensus.barycentric.row(i) = bary.transpose();
            }
          }
      }
    });
    for (int p = 0; p < P; ++p) {
      closest[p] = out.consensus.On(targets.scans[out.used[p]], targets.faces);
      const Eigen::VectorXd d = (closest[p] - deformers[p].vertices()).rowwise().norm();
      std::vector<double> sorted(d.data(), d.data() + d.size());
      std::nth_element(sorted.begin(), sorted.begin() + nv / 2, sorted.end());
      const double threshold = std::max(options.registration.outlier_floor_m,
                                        options.registration.outlier_factor * sorted[nv / 2]);
      for (int i = 0; i < nv; ++i)
        weight[p][i] = d[i] <= threshold ? out.omega(i, out.used[p]) : 0.0;
    }
  };
  for (size_t k = 0; k < stages.size(); ++k) {
    const RegistrationStage& stage = stages[k];
    for (int it = 0; it < stage.iterations; ++it) {
      if (stage.alpha > 0) update();
      double move = 0;
      for (int p = 0; p < P; ++p) {
        SCAPE_ASSIGN_OR_RETURN(const double m, deformers[p].Step(stage, closest[p], weight[p]));
        move = std::max(move, m);
      }
      if (options.progress)
        options.progress("joint fit", (k + (it + 1.0) / stage.iterations) / stages.size());
      if (move < options.registration.tolerance_m) break;
    }
  }
  if (options.progress) options.progress("joint fit", 1.0);
  update();
  for (LaplacianDeformer& d : deformers) out.deformed.push_back(d.vertices());
  out.joint_seconds = SecondsSince(t_joint);
  return out;
}

}  // namespace scape
