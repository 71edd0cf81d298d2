#include "core/register/hole_filling.h"

#include <cmath>

#include <Eigen/Dense>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include "absl/strings/str_cat.h"
#include "core/geometry/mesh_ops.h"
#include "core/geometry/rigid3.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

using Sparse = Eigen::SparseMatrix<double>;

absl::Status Invalid(const std::string& message) {
  return absl::InvalidArgumentError(absl::StrCat("hole filling: ", message));
}

// Rows `keep` of `v`.
Vertices Rows(const Vertices& v, const std::vector<int>& keep) {
  Vertices out(keep.size(), 3);
  for (size_t i = 0; i < keep.size(); ++i) out.row(i) = v.row(keep[i]);
  return out;
}

// `v` moved by the rigid motion m.
Vertices Moved(const Vertices& v, const Rigid3d& m) {
  return ((v * m.rotation.transpose()).rowwise() + m.translation.transpose()).eval();
}

}  // namespace

absl::Status HoleFillOptions::Validate() const {
  if (!(observed_distance_m > 0)) return Invalid("observed_distance_m must be > 0");
  if (!(shape_smoothness > 0) || !(identity_pull >= 0))
    return Invalid("shape_smoothness must be > 0 and identity_pull >= 0");
  if (!(beta_ridge >= 0)) return Invalid("beta_ridge must be >= 0");
  return absl::OkStatus();
}

absl::StatusOr<HoleFillResult> FillHoles(const Synthesizer& synthesizer,
                                         const NonrigidResult& registered,
                                         const HoleFillOptions& options) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  const ScapeModel& model = synthesizer.model();
  const Faces& faces = model.template_mesh.faces;
  const int nv = model.NumVertices(), nf = model.NumFaces(), k = model.NumBetas();
  if (registered.vertices.rows() != nv)
    return Invalid(absl::StrCat("the registration has ", registered.vertices.rows(),
                                " vertices; the model's template has ", nv));
  if (registered.distance.size() != nv || static_cast<int>(registered.matched.size()) != nv)
    return Invalid(absl::StrCat("the registration's distances (", registered.distance.size(),
                                ") and matches (", registered.matched.size(),
                                ") are not one per vertex (", nv, ")"));
  if (k == 0) return Invalid("the model has no shape components");
  HoleFillResult out;
  out.observed.assign(nv, 0);
  std::vector<int> seen;
  for (int v = 0; v < nv; ++v) {
    out.observed[v] =
        registered.matched[v] && registered.distance[v] <= options.observed_distance_m ? 1 : 0;
    if (out.observed[v]) seen.push_back(v);
  }
  std::vector<uint8_t> available(nf, 0);
  for (int f = 0; f < nf; ++f) {
    available[f] =
        out.observed[faces(f, 0)] && out.observed[faces(f, 1)] && out.observed[faces(f, 2)];
    out.available_faces += available[f];
  }
  if (out.available_faces < nf / 10)
    return Invalid(absl::StrCat("only ", out.available_faces, " of ", nf,
                                " template faces lie on the scan (is it registered?)"));

  // The registration in the model's frame: onto the mean body in the rest pose.
  BodyParams rest;
  rest.body_pose = Eigen::VectorXd::Zero(model.skeleton.NumPoseDofs());
  BodyMesh mean;
  SCAPE_RETURN_IF_ERROR(synthesizer.Synthesize(rest, &mean));
  const Rigid3d to_model =
      RigidAlignment(Rows(registered.vertices, seen), Rows(mean.vertices, seen));
  const Vertices y = Moved(registered.vertices, to_model);

  // Each part's rotation R_p (the scan's posture about the rest pose): its seen vertices of the
  // mean body aligned onto the registration's; a part the scan barely saw turns with its parent.
  const Skeleton& skel = model.skeleton;
  const int nj = skel.NumJoints();
  std::vector<std::vector<int>> part_seen(nj);
  {
    std::vector<std::vector<uint8_t>> in(nj, std::vector<uint8_t>(nv, 0));
    for (int f = 0; f < nf; ++f)
      for (int c = 0; c < 3; ++c) in[model.face_part[f]][faces(f, c)] = 1;
    for (int j = 0; j < nj; ++j)
      for (int v : seen)
        if (in[j][v]) part_seen[j].push_back(v);
  }
  std::vector<Eigen::Matrix3d> world(nj, Eigen::Matrix3d::Identity());
  for (int j = 0; j < nj; ++j) {
    if (part_seen[j].size() >= 10) {
      world[j] = RigidAlignment(Rows(mean.vertices, part_seen[j]), Rows(y, part_seen[j])).rotation;
    } else if (j > 0) {
      world[j] = world[skel.joint(j).parent];
    }
  }
  SkeletonPose pose;
  pose.world_rotations = world;
  pose.local_rotations.resize(nj);
  pose.local_rotations[0] = world[0];
  for (int j = 1; j < nj; ++j)
    pose.local_rotations[j] = world[skel.joint(j).parent].transpose() * world[j];

  // The template's edges under the rest pose's Q_k, and the registration's.
  Eigen::MatrixXd q(nf, 6), e(nf, 6);
  double edge2 = 0;
  for (int f = 0; f < nf; ++f) {
    const size_t base = model.PoseCoeffOffset(f);
    const int n = model.NumPoseFeatures(f);
    Eigen::Matrix3d q0;
    for (int r = 0; r < 9; ++r) q0(r / 3, r % 3) = model.pose_coeffs[base + r * n];
    const Eigen::Vector3d x0 = model.template_mesh.vertices.row(faces(f, 0)).transpose();
    for (int j = 0; j < 2; ++j) {
      const Eigen::Vector3d x = model.template_mesh.vertices.row(faces(f, j + 1)).transpose() - x0;
      q.block<1, 3>(f, 3 * j) = (q0 * x).transpose();
      e.block<1, 3>(f, 3 * j) = (world[model.face_part[f]].transpose() *
                                 (y.row(faces(f, j + 1)) - y.row(faces(f, 0))).transpose())
                                    .transpose();
      edge2 += x.squaredNorm() / (2.0 * nf);
    }
  }

  // Eq. 8, one system per row r of S (the same matrix): unknowns s_f (3 values) per face.
  std::vector<Eigen::Triplet<double>> t;
  const double ws = options.shape_smoothness * edge2, wi = options.identity_pull * edge2;
  for (int f = 0; f < nf; ++f) {
    Eigen::Matrix3d a = wi * Eigen::Matrix3d::Identity();
    if (available[f])
      for (int j = 0; j < 2; ++j)
        a += q.block<1, 3>(f, 3 * j).transpose() * q.block<1, 3>(f, 3 * j);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) t.emplace_back(3 * f + r, 3 * f + c, a(r, c));
  }
  for (const EdgeFaces& ef : EdgesWithFaces(faces)) {
    if (ef.f1 < 0) continue;
    for (int c = 0; c < 3; ++c) {
      t.emplace_back(3 * ef.f0 + c, 3 * ef.f0 + c, ws);
      t.emplace_back(3 * ef.f1 + c, 3 * ef.f1 + c, ws);
      t.emplace_back(3 * ef.f0 + c, 3 * ef.f1 + c, -ws);
      t.emplace_back(3 * ef.f1 + c, 3 * ef.f0 + c, -ws);
    }
  }
  Sparse normal(3 * nf, 3 * nf);
  normal.setFromTriplets(t.begin(), t.end());
  const Eigen::SimplicialLDLT<Sparse> solver(normal);
  if (solver.info() != Eigen::Success) return Invalid("Eq. 8's system is singular");
  Eigen::MatrixXd s(nf, 9);  // Ŝ_f row-major
  for (int r = 0; r < 3; ++r) {
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(3 * nf);
    for (int f = 0; f < nf; ++f) {
      rhs[3 * f + r] += wi;
      if (available[f])
        for (int j = 0; j < 2; ++j)
          rhs.segment<3>(3 * f) += e(f, 3 * j + r) * q.block<1, 3>(f, 3 * j).transpose();
    }
    const Eigen::VectorXd x = solver.solve(rhs);
    for (int f = 0; f < nf; ++f) s.block<1, 3>(f, 3 * r) = x.segment<3>(3 * f).transpose();
  }

  // Eq. 10 in the edge norm over the available faces: Σ ‖(μ_f + U_f diag σ β − Ŝ_f) q_fj‖².
  Eigen::MatrixXd ata = Eigen::MatrixXd::Zero(k, k);
  Eigen::VectorXd atb = Eigen::VectorXd::Zero(k);
  Eigen::MatrixXd rows(6, k);
  Eigen::VectorXd rhs(6);
  for (int f = 0; f < nf; ++f) {
    if (!available[f]) continue;
    for (int j = 0; j < 2; ++j) {
      const Eigen::Vector3d qj = q.block<1, 3>(f, 3 * j).transpose();
      const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> mu(
          model.shape_mean.data() + 9 * static_cast<Eigen::Index>(f));
      Eigen::Matrix<double, 3, 3, Eigen::RowMajor> sf;
      for (int c = 0; c < 9; ++c) sf(c / 3, c % 3) = s(f, c);
      rhs.segment<3>(3 * j) = (sf - mu) * qj;
      for (int b = 0; b < k; ++b) {
        Eigen::Matrix<double, 3, 3, Eigen::RowMajor> u;
        for (int c = 0; c < 9; ++c) u(c / 3, c % 3) = model.shape_basis(9 * f + c, b);
        rows.block<3, 1>(3 * j, b) = model.shape_stddev[b] * (u * qj);
      }
    }
    ata += rows.transpose() * rows;
    atb += rows.transpose() * rhs;
  }
  ata.diagonal().array() += options.beta_ridge * edge2 * out.available_faces;
  out.betas = ata.ldlt().solve(atb);

  // The model's body of β̂, aligned onto the seen vertices; the patches' offsets interpolated
  // harmonically (the uniform graph Laplacian zero on the unseen vertices) from the seen
  // neighbours' offsets along the body's normals: a registration slides along the surface, and
  // its tangential part would carry that sliding into the patch.
  BodyMesh body;
  SCAPE_RETURN_IF_ERROR(
      synthesizer.SynthesizeFromPose(pose, out.betas, Eigen::Vector3d::Zero(), &body));
  const Rigid3d body_to_y = RigidAlignment(Rows(body.vertices, seen), Rows(y, seen));
  const Vertices m = Moved(body.vertices, body_to_y);
  const Vertices normals = VertexNormals(TriMesh{m, faces});
  std::vector<int> slot(nv, -1), unseen;
  for (int v = 0; v < nv; ++v)
    if (!out.observed[v]) {
      slot[v] = static_cast<int>(unseen.size());
      unseen.push_back(v);
    }
  out.filled_vertices = static_cast<int>(unseen.size());
  Vertices filled = y;
  if (!unseen.empty()) {
    const std::vector<std::vector<int>> adjacency = VertexAdjacency(faces, nv);
    std::vector<Eigen::Triplet<double>> lt;
    Eigen::MatrixXd b = Eigen::MatrixXd::Zero(unseen.size(), 3);
    for (size_t i = 0; i < unseen.size(); ++i) {
      const int v = unseen[i];
      lt.emplace_back(i, i, static_cast<double>(adjacency[v].size()));
      for (int w : adjacency[v]) {
        if (slot[w] >= 0) {
          lt.emplace_back(i, slot[w], -1.0);
        } else {
          const Eigen::RowVector3d n = normals.row(w);
          b.row(i) += (y.row(w) - m.row(w)).dot(n) * n;
        }
      }
    }
    Sparse lap(unseen.size(), unseen.size());
    lap.setFromTriplets(lt.begin(), lt.end());
    lap.diagonal().array() += 1e-9;  // an island with no seen neighbour keeps the model's patch
    const Eigen::SimplicialLDLT<Sparse> harmonic(lap);
    if (harmonic.info() != Eigen::Success) return Invalid("the patches' offsets are singular");
    const Eigen::MatrixXd d = harmonic.solve(b);
    for (size_t i = 0; i < unseen.size(); ++i) filled.row(unseen[i]) = m.row(unseen[i]) + d.row(i);
  }
  const Rigid3d back = to_model.Inverse();
  out.filled = Moved(filled, back);
  out.model_body = Moved(m, back);
  return out;
}

}  // namespace scape
