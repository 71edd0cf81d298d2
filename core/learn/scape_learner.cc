#include "core/learn/scape_learner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <unordered_map>

#include <Eigen/Dense>
#include <Eigen/SparseCholesky>

#include "absl/strings/str_cat.h"
#include "core/body/rotation.h"
#include "core/body/synthesizer.h"
#include "core/util/log.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

using Clock = std::chrono::steady_clock;
using SpMat = Eigen::SparseMatrix<double>;
using Mat39 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
// Per-face pairs of 3-vectors (the two edges of each triangle), #F by 6.
using FaceEdges = Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>;
// Per-face 3×3 matrices stored row-major, #F by 9.
using FaceMatrices = Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

FaceEdges Edges(const Faces& faces, const Vertices& v) {
  FaceEdges e(faces.rows(), 6);
  for (int k = 0; k < faces.rows(); ++k) {
    e.block<1, 3>(k, 0) = v.row(faces(k, 1)) - v.row(faces(k, 0));
    e.block<1, 3>(k, 3) = v.row(faces(k, 2)) - v.row(faces(k, 0));
  }
  return e;
}

// Pairs of faces sharing an edge (each pair once).
std::vector<std::pair<int, int>> AdjacentFacePairs(const Faces& faces) {
  std::unordered_map<uint64_t, int> first;
  first.reserve(faces.rows() * 3);
  std::vector<std::pair<int, int>> pairs;
  for (int k = 0; k < faces.rows(); ++k) {
    for (int c = 0; c < 3; ++c) {
      const uint64_t a = faces(k, c), b = faces(k, (c + 1) % 3);
      const uint64_t key = std::min(a, b) << 32 | std::max(a, b);
      auto [it, inserted] = first.emplace(key, k);
      if (!inserted) pairs.emplace_back(it->second, k);
    }
  }
  return pairs;
}

// Solves for one 3×3 matrix M_k per triangle:
//   min Σ_k Σ_j ‖M_k a_{k,j} − b_{k,j}‖² + w_s Σ_{(k,k')} ‖M_k − M_k'‖²_F + w_r Σ_k ‖M_k − I‖²_F.
// The rows of M separate into three problems with the same 3F×3F matrix, factored once.
class TriangleMatrixSolver {
 public:
  absl::Status Factor(const FaceEdges& a, const std::vector<std::pair<int, int>>& pairs, double w_s,
                      double w_r) {
    a_ = a;
    w_r_ = w_r;
    const int nf = static_cast<int>(a.rows());
    std::vector<Eigen::Triplet<double>> trip;
    trip.reserve(9 * nf + 12 * pairs.size());
    for (int k = 0; k < nf; ++k) {
      const Eigen::Vector3d a1 = a.block<1, 3>(k, 0).transpose(),
                            a2 = a.block<1, 3>(k, 3).transpose();
      const Eigen::Matrix3d m =
          a1 * a1.transpose() + a2 * a2.transpose() + w_r * Eigen::Matrix3d::Identity();
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) trip.emplace_back(3 * k + r, 3 * k + c, m(r, c));
    }
    for (auto [k, l] : pairs) {
      for (int c = 0; c < 3; ++c) {
        trip.emplace_back(3 * k + c, 3 * k + c, w_s);
        trip.emplace_back(3 * l + c, 3 * l + c, w_s);
        trip.emplace_back(3 * k + c, 3 * l + c, -w_s);
        trip.emplace_back(3 * l + c, 3 * k + c, -w_s);
      }
    }
    SpMat m(3 * nf, 3 * nf);
    m.setFromTriplets(trip.begin(), trip.end());
    solver_.compute(m);
    if (solver_.info() != Eigen::Success)
      return absl::InternalError("learning: the per-triangle system could not be factored");
    return absl::OkStatus();
  }

  // b: #F by 6 target edges; returns #F by 9 matrices (row-major).
  FaceMatrices Solve(const FaceEdges& b) const {
    const int nf = static_cast<int>(a_.rows());
    Eigen::MatrixXd rhs(3 * nf, 3);
    for (int k = 0; k < nf; ++k) {
      for (int l = 0; l < 3; ++l) {
        const Eigen::Vector3d r = a_.block<1, 3>(k, 0).transpose() * b(k, l) +
                                  a_.block<1, 3>(k, 3).transpose() * b(k, 3 + l) +
                                  w_r_ * Eigen::Vector3d::Unit(l);
        rhs.block<3, 1>(3 * k, l) = r;
      }
    }
    const Eigen::MatrixXd x = solver_.solve(rhs);
    FaceMatrices out(nf, 9);
    for (int k = 0; k < nf; ++k)
      for (int l = 0; l < 3; ++l)
        for (int c = 0; c < 3; ++c) out(k, 3 * l + c) = x(3 * k + c, l);
    return out;
  }

 private:
  FaceEdges a_;
  double w_r_ = 0;
  Eigen::SimplicialLDLT<SpMat> solver_;
};

// Vertices of the faces of each part.
std::vector<std::vector<int>> PartVertices(const Database& db) {
  const int nj = static_cast<int>(db.joints.size());
  std::vector<std::vector<char>> used(nj, std::vector<char>(db.template_mesh.NumVertices(), 0));
  for (int k = 0; k < db.template_mesh.NumFaces(); ++k)
    for (int c = 0; c < 3; ++c) used[db.face_part[k]][db.template_mesh.faces(k, c)] = 1;
  std::vector<std::vector<int>> out(nj);
  for (int j = 0; j < nj; ++j)
    for (int v = 0; v < db.template_mesh.NumVertices(); ++v)
      if (used[j][v]) out[j].push_back(v);
  return out;
}

// Kabsch: rotation R and translation t with R·x + t ≈ y over the listed vertices. Eigen::umeyama
// computes the same rotation but not bit for bit, which would change every model learned from
// meshes without ground-truth poses.
void Align(const Vertices& x, const Vertices& y, const std::vector<int>& vs, Eigen::Matrix3d* r,
           Eigen::Vector3d* t) {
  Eigen::Vector3d cx = Eigen::Vector3d::Zero(), cy = Eigen::Vector3d::Zero();
  for (int v : vs) {
    cx += x.row(v).transpose();
    cy += y.row(v).transpose();
  }
  cx /= vs.size();
  cy /= vs.size();
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (int v : vs) h += (x.row(v).transpose() - cx) * (y.row(v).transpose() - cy).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  *r = svd.matrixV() * d * svd.matrixU().transpose();
  *t = cy - *r * cx;
}

// Kabsch rotation of each part (identity for a part without vertices).
std::vector<Eigen::Matrix3d> PartRotations(const Vertices& template_vertices,
                                           const std::vector<std::vector<int>>& parts,
                                           const Vertices& vertices) {
  std::vector<Eigen::Matrix3d> out(parts.size(), Eigen::Matrix3d::Identity());
  Eigen::Vector3d t;
  for (size_t j = 0; j < parts.size(); ++j)
    if (!parts[j].empty()) Align(template_vertices, vertices, parts[j], &out[j], &t);
  return out;
}

SkeletonPose PoseFromRotations(const Skeleton& skel, const std::vector<Eigen::Matrix3d>& world) {
  SkeletonPose pose;
  const int nj = skel.NumJoints();
  pose.world_rotations = world;
  pose.local_rotations.resize(nj);
  pose.joint_positions.setZero(nj, 3);
  pose.local_rotations[0] = world[0];
  for (int j = 1; j < nj; ++j)
    pose.local_rotations[j] = world[skel.joint(j).parent].transpose() * world[j];
  return pose;
}

// Mean vertex distance (m) after removing the mean offset, and the worst vertex.
std::pair<double, double> VertexError(const Vertices& a, const Vertices& b) {
  const Eigen::RowVector3d offset = (b - a).colwise().mean();
  const Eigen::VectorXd d = ((a.rowwise() + offset) - b).rowwise().norm();
  return {d.mean(), d.maxCoeff()};
}

bool HeldOut(int i, int every) { return every > 0 && i % every == 1; }

}  // namespace

absl::Status LearnOptions::Validate() const {
  if (components < 0) return absl::InvalidArgumentError("LearnOptions.components must be >= 0");
  if (!(explained_variance > 0 && explained_variance <= 1))
    return absl::InvalidArgumentError("LearnOptions.explained_variance must be in (0, 1]");
  if (max_components < 1)
    return absl::InvalidArgumentError("LearnOptions.max_components must be >= 1");
  if (joints_per_face < 1 || joints_per_face > kMaxPoseJointsPerFace)
    return absl::InvalidArgumentError(
        absl::StrCat("LearnOptions.joints_per_face must be in [1, ", kMaxPoseJointsPerFace, "]"));
  if (!(pose_smoothness >= 0) || !(shape_smoothness >= 0) || !(identity_pull > 0) ||
      !(pose_ridge > 0))
    return absl::InvalidArgumentError(
        "LearnOptions: smoothness weights must be >= 0, identity_pull and pose_ridge > 0");
  if (holdout_every < 0 || holdout_every == 1)
    return absl::InvalidArgumentError("LearnOptions.holdout_every must be 0 or >= 2");
  return absl::OkStatus();
}

std::vector<Eigen::Matrix3d> PartRotations(const Database& db, const Vertices& vertices) {
  return PartRotations(db.template_mesh.vertices, PartVertices(db), vertices);
}

namespace {

// The meshes of each set, every holdout_every-th held out (LearnOptions::holdout_every).
struct MeshSplit {
  std::vector<int> pose_train, pose_test, shape_train, shape_test;
};

absl::StatusOr<MeshSplit> SplitMeshes(const Database& db, int holdout_every) {
  MeshSplit split;
  const auto pose = db.MeshesOf(DatabaseSet::kPose), shape = db.MeshesOf(DatabaseSet::kShape);
  for (size_t i = 0; i < pose.size(); ++i)
    (HeldOut(i, holdout_every) ? split.pose_test : split.pose_train).push_back(pose[i]);
  for (size_t i = 0; i < shape.size(); ++i)
    (HeldOut(i, holdout_every) ? split.shape_test : split.shape_train).push_back(shape[i]);
  if (split.pose_train.empty())
    return absl::InvalidArgumentError(
        absl::StrCat("database '", db.name, "': no pose-set meshes to learn from"));
  if (split.shape_train.size() < 2)
    return absl::InvalidArgumentError(absl::StrCat(
        "database '", db.name, "': at least 2 shape-set meshes are needed to learn from"));
  return split;
}

// Stage 1, the rigid part rotations R_p (seed §3, "Rigid deformations"): the pose of every
// pose-set mesh (indexed like db.meshes; other entries stay empty), from its ground-truth
// parameters where it has them and `use_ground_truth`, else by closed-form alignment of each
// part's vertices. `source` receives which of the two was used, for the report.
std::vector<SkeletonPose> PoseSetRotations(const Database& db, const Skeleton& skel,
                                           const std::vector<std::vector<int>>& parts,
                                           bool use_ground_truth, std::string* source) {
  const auto has_gt = [&](int i) { return use_ground_truth && db.meshes[i].params.has_value(); };
  int num_gt = 0;
  const auto pose_set = db.MeshesOf(DatabaseSet::kPose);
  for (int i : pose_set) num_gt += has_gt(i) ? 1 : 0;
  *source = num_gt == static_cast<int>(pose_set.size()) ? "ground truth"
            : num_gt == 0                               ? "procrustes"
                          : absl::StrCat("ground truth for ", num_gt, " of ", pose_set.size(),
                                         " poses, else procrustes");
  std::vector<SkeletonPose> poses(db.meshes.size());
  for (int i : pose_set) {
    poses[i] = has_gt(i) ? skel.Pose(*db.meshes[i].params)
                         : PoseFromRotations(skel, PartRotations(db.template_mesh.vertices, parts,
                                                                 db.meshes[i].vertices));
  }
  return poses;
}

// The joints each triangle's Q depends on: the nearest `joints_per_face` joints adjacent to its
// part (by distance from the triangle's centroid to their rest positions), ascending; fills
// model->pose_joints and pose_joint_offsets.
void AssignPoseJoints(const Database& db, const Skeleton& skel, int joints_per_face,
                      ScapeModel* model) {
  const Faces& faces = db.template_mesh.faces;
  const int nf = db.template_mesh.NumFaces();
  model->pose_joint_offsets.assign(nf + 1, 0);
  model->pose_joints.clear();
  for (int k = 0; k < nf; ++k) {
    std::vector<int> adj = skel.AdjacentJoints(db.face_part[k]);
    const Eigen::Vector3d c =
        (db.template_mesh.vertices.row(faces(k, 0)) + db.template_mesh.vertices.row(faces(k, 1)) +
         db.template_mesh.vertices.row(faces(k, 2)))
            .transpose() /
        3.0;
    std::sort(adj.begin(), adj.end(), [&](int a, int b) {
      return (skel.joint(a).rest_position - c).squaredNorm() <
             (skel.joint(b).rest_position - c).squaredNorm();
    });
    adj.resize(std::min<size_t>(adj.size(), joints_per_face));
    std::sort(adj.begin(), adj.end());
    model->pose_joints.insert(model->pose_joints.end(), adj.begin(), adj.end());
    model->pose_joint_offsets[k + 1] = static_cast<int>(model->pose_joints.size());
  }
}

// Stages 2 and 3, the pose deformations (seed §3, "Non-rigid pose-dependent deformations"): per
// training pose, Q_k of every triangle from Eq. 2,
//   min_Q Σ_k Σ_j ‖R_{p[k]} Q_k x_{k,j} − y_{k,j}‖² + ρ_Q Σ_{k~k', same part} ‖Q_k − Q_k'‖²
//         + w_I Σ_k ‖Q_k − I‖²,
// then per triangle the ridge regression of vec(Q_k) on its pose features [1, vec(R_j − I) of its
// pose joints j], accumulated over the poses as normal equations. Fills model->pose_coeffs.
absl::Status LearnPoseRegressors(const Database& db, const std::vector<SkeletonPose>& poses,
                                 const std::vector<int>& pose_train, const FaceEdges& x,
                                 const std::vector<std::pair<int, int>>& all_pairs, double edge2,
                                 const LearnOptions& options, ScapeModel* model,
                                 const std::function<void(double)>& tick) {
  const Faces& faces = db.template_mesh.faces;
  const int nf = db.template_mesh.NumFaces(), nj = model->skeleton.NumJoints();
  std::vector<std::pair<int, int>> part_pairs;
  for (auto [a, b] : all_pairs)
    if (db.face_part[a] == db.face_part[b]) part_pairs.emplace_back(a, b);
  TriangleMatrixSolver q_solver;
  SCAPE_RETURN_IF_ERROR(q_solver.Factor(x, part_pairs, options.pose_smoothness * edge2,
                                        options.identity_pull * edge2));
  constexpr int kF = kPoseFeaturesPerJoint;
  const int max_n = 1 + kF * options.joints_per_face;
  std::vector<Eigen::MatrixXd> tt(nf, Eigen::MatrixXd::Zero(max_n, max_n));
  std::vector<Eigen::MatrixXd> tq(nf, Eigen::MatrixXd::Zero(max_n, 9));
  Eigen::MatrixXd features = Eigen::MatrixXd::Zero(kF, nj);  // column j: joint j's PoseFeatures
  for (size_t n = 0; n < pose_train.size(); ++n) {
    const int i = pose_train[n];
    const SkeletonPose& pose = poses[i];
    for (int j = 1; j < nj; ++j) PoseFeatures(pose.local_rotations[j], features.col(j).data());
    const FaceEdges y = Edges(faces, db.meshes[i].vertices);
    FaceEdges b(nf, 6);
    for (int k = 0; k < nf; ++k) {
      const Eigen::Matrix3d rt = pose.world_rotations[db.face_part[k]].transpose();
      b.block<1, 3>(k, 0) = (rt * y.block<1, 3>(k, 0).transpose()).transpose();
      b.block<1, 3>(k, 3) = (rt * y.block<1, 3>(k, 3).transpose()).transpose();
    }
    const FaceMatrices q = q_solver.Solve(b);
    for (int k = 0; k < nf; ++k) {
      const int nk = model->NumPoseFeatures(k);
      Eigen::VectorXd t(nk);
      t[0] = 1.0;
      for (int a = 0; a < model->NumPoseJoints(k); ++a)
        t.segment<kF>(1 + kF * a) =
            features.col(model->pose_joints[model->pose_joint_offsets[k] + a]);
      tt[k].topLeftCorner(nk, nk) += t * t.transpose();
      tq[k].topRows(nk) += t * q.row(k);
    }
    tick((n + 1.0) / pose_train.size());
  }
  model->pose_coeffs.assign(model->NumPoseCoeffs(), 0.0);
  const double ridge = options.pose_ridge * pose_train.size();
  for (int k = 0; k < nf; ++k) {
    const int nk = model->NumPoseFeatures(k);
    Eigen::MatrixXd a = tt[k].topLeftCorner(nk, nk);
    Eigen::MatrixXd rhs = tq[k].topRows(nk);
    for (int c = 1; c < nk; ++c) a(c, c) += ridge;
    a(0, 0) += 1e-9;
    const Eigen::MatrixXd w = a.ldlt().solve(rhs);  // nk by 9: W_kᵀ
    const size_t base = model->PoseCoeffOffset(k);
    for (int r = 0; r < 9; ++r)
      for (int c = 0; c < nk; ++c) model->pose_coeffs[base + r * nk + c] = w(c, r);
  }
  return absl::OkStatus();
}

// Stage 4, the shape deformations (seed §3, "Non-rigid body shape-dependent deformations", Eq. 3)
// in the standard pose (R = I, Q = Q(0)):
//   min_D Σ_k Σ_j ‖D_k (Q_k x_{k,j}) − y_{k,j}‖² + ρ_D Σ_{k~k'} ‖D_k − D_k'‖² + w_I Σ_k ‖D_k − I‖².
class ShapeDeformations {
 public:
  // Factors the system for the template's standard-pose edges Q_k(0)·x_k (`model`'s regressors at
  // the rest pose).
  absl::Status Factor(const ScapeModel& model, const FaceEdges& x,
                      const std::vector<std::pair<int, int>>& all_pairs, double edge2,
                      const LearnOptions& options) {
    const int nf = static_cast<int>(x.rows());
    qx_.resize(nf, 6);
    for (int k = 0; k < nf; ++k) {
      const size_t base = model.PoseCoeffOffset(k);
      const int nk = model.NumPoseFeatures(k);
      Mat39 q0;
      for (int r = 0; r < 9; ++r) q0(r / 3, r % 3) = model.pose_coeffs[base + r * nk];
      qx_.block<1, 3>(k, 0) = (q0 * x.block<1, 3>(k, 0).transpose()).transpose();
      qx_.block<1, 3>(k, 3) = (q0 * x.block<1, 3>(k, 3).transpose()).transpose();
    }
    return solver_.Factor(qx_, all_pairs, options.shape_smoothness * edge2,
                          options.identity_pull * edge2);
  }

  // The stacked D_k (9·#F, row-major per triangle) of a shape-set mesh.
  Eigen::VectorXd Of(const Faces& faces, const Vertices& vertices) const {
    const FaceMatrices d = solver_.Solve(Edges(faces, vertices));
    return Eigen::Map<const Eigen::VectorXd>(d.data(), d.size()).eval();
  }

  // The edges a stacked deformation makes, D_k (Q_k x_k) of each triangle's two standard-pose
  // edges: 6·#F. Their squared norm is the PCA's norm.
  Eigen::VectorXd EdgesOf(const Eigen::VectorXd& d) const {
    const int nf = static_cast<int>(qx_.rows());
    Eigen::VectorXd e(6 * static_cast<Eigen::Index>(nf));
    for (int k = 0; k < nf; ++k) {
      const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> dk(d.data() + 9 * k);
      e.segment<3>(6 * k) = dk * qx_.block<1, 3>(k, 0).transpose();
      e.segment<3>(6 * k + 3) = dk * qx_.block<1, 3>(k, 3).transpose();
    }
    return e;
  }

 private:
  FaceEdges qx_;
  TriangleMatrixSolver solver_;
};

// Stage 5's result: the shape space (seed §3, "Learning the SCAPE model").
struct ShapePca {
  Eigen::VectorXd mean;          // 9·#F: μ, the training subjects' mean deformation
  Eigen::MatrixXd basis;         // 9·#F by `available`: unit-length components U
  Eigen::VectorXd stddev;        // per component, the coefficients' stddev along `basis`
  Eigen::MatrixXd edge_basis;    // 6·#F by `available`: the edges of each unit-edge-norm component
  Eigen::VectorXd coeff_stddev;  // per component, the subjects' stddev in the edge norm
  int available = 0;             // components with non-zero variance (at most max_components)
  int chosen = 0;                // the model's components, 1 .. available
  double explained_variance = 0;
};

// Stage 5, the PCA of the training subjects' deformations `dmat` (9·#F by subjects, consumed)
// through the Gram matrix of their centred deformations in the norm of the edges they make,
// Σ_k ‖D_k (Q_k x_k)‖² over each triangle's standard-pose edges. Components are chosen by
// options.components or by explained variance.
ShapePca LearnShapePca(const ShapeDeformations& shapes, Eigen::MatrixXd dmat,
                       const LearnOptions& options) {
  ShapePca pca;
  const int ns = static_cast<int>(dmat.cols());
  const Eigen::Index edge_rows = dmat.rows() / 9 * 6;
  pca.mean = dmat.rowwise().mean();
  dmat.colwise() -= pca.mean;
  Eigen::MatrixXd gram;
  {
    Eigen::MatrixXd emat(edge_rows, ns);
    for (int s = 0; s < ns; ++s) emat.col(s) = shapes.EdgesOf(dmat.col(s));
    gram = emat.transpose() * emat;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram);
  const Eigen::VectorXd lambda = eig.eigenvalues().reverse().cwiseMax(0.0);
  const Eigen::MatrixXd vecs = eig.eigenvectors().rowwise().reverse();
  const double total = lambda.sum();
  int available = 0;
  while (available < std::min(ns - 1, options.max_components) && lambda[available] > 1e-12 * total)
    ++available;
  int k_chosen = options.components;
  if (k_chosen == 0) {
    double acc = 0;
    while (k_chosen < available && acc < options.explained_variance * total)
      acc += lambda[k_chosen++];
  }
  k_chosen = std::max(1, std::min(k_chosen, available));
  pca.basis.resize(dmat.rows(), available);
  pca.stddev.resize(available);
  // Component c, b_c = dmat·v_c / √λ_c, has unit edge norm, and the subjects' coefficients on it
  // are √λ_c·v_c; the model keeps it unit length in the plain norm, its length moved into the
  // stddev. `edge_basis` holds the edges of each b_c, for projecting the held-out subjects.
  pca.edge_basis.resize(edge_rows, available);
  pca.coeff_stddev.resize(available);
  for (int c = 0; c < available; ++c) {
    pca.basis.col(c) = dmat * vecs.col(c) / std::sqrt(lambda[c]);
    pca.edge_basis.col(c) = shapes.EdgesOf(pca.basis.col(c));
    pca.coeff_stddev[c] = std::sqrt(lambda[c] / std::max(1, ns - 1));
    const double length = pca.basis.col(c).norm();
    pca.basis.col(c) /= length;
    pca.stddev[c] = length * pca.coeff_stddev[c];
  }
  pca.available = available;
  pca.chosen = k_chosen;
  pca.explained_variance = total > 0 ? lambda.head(k_chosen).sum() / total : 1.0;
  return pca;
}

// The held-out poses' errors: the pose subject's own shape (D = I: the template is the pose
// subject) with the learned Q against rigid parts (Q = I) and, when the database has skin weights,
// linear blend skinning with per-part rigid transforms fitted to each mesh; rotations from the
// same source as learning. Fills the report's pose figures.
absl::Status EvaluateHeldOutPoses(const Database& db, const ScapeModel& model,
                                  const std::vector<SkeletonPose>& poses,
                                  const std::vector<std::vector<int>>& parts,
                                  const std::vector<int>& pose_test, int joints_per_face,
                                  LearnReport* report) {
  const int nf = model.NumFaces(), nj = model.skeleton.NumJoints();
  auto pose_model = std::make_shared<ScapeModel>(model);
  pose_model->shape_mean = Eigen::VectorXd::Zero(9 * static_cast<Eigen::Index>(nf));
  for (int k = 0; k < nf; ++k)
    for (int d = 0; d < 3; ++d) pose_model->shape_mean[9 * k + 4 * d] = 1.0;
  pose_model->shape_basis.resize(9 * static_cast<Eigen::Index>(nf), 0);
  pose_model->shape_stddev.resize(0);
  auto rigid_model = std::make_shared<ScapeModel>(*pose_model);
  SetIdentityPoseRegressors(rigid_model.get(), joints_per_face);
  SCAPE_ASSIGN_OR_RETURN(auto pose_synth, Synthesizer::Create(pose_model));
  SCAPE_ASSIGN_OR_RETURN(auto rigid_synth, Synthesizer::Create(rigid_model));
  double err = 0, base = 0, skin = 0, worst = 0;
  BodyMesh out;
  for (int i : pose_test) {
    const DatabaseMesh& m = db.meshes[i];
    const SkeletonPose& pose = poses[i];
    SCAPE_RETURN_IF_ERROR(pose_synth->SynthesizeFromPose(pose, {}, Eigen::Vector3d::Zero(), &out));
    auto [e, w] = VertexError(out.vertices, m.vertices);
    LearnReport::PoseError pe{m.pose, 1000 * e};
    err += e;
    worst = std::max(worst, w);
    SCAPE_RETURN_IF_ERROR(rigid_synth->SynthesizeFromPose(pose, {}, Eigen::Vector3d::Zero(), &out));
    pe.rigid_mm = 1000 * VertexError(out.vertices, m.vertices).first;
    base += pe.rigid_mm / 1000;
    if (db.skin_weights.size() > 0) {
      std::vector<Eigen::Matrix3d> r(nj, Eigen::Matrix3d::Identity());
      std::vector<Eigen::Vector3d> t(nj, Eigen::Vector3d::Zero());
      for (int j = 0; j < nj; ++j)
        if (!parts[j].empty()) Align(db.template_mesh.vertices, m.vertices, parts[j], &r[j], &t[j]);
      Vertices lbs = Vertices::Zero(db.template_mesh.NumVertices(), 3);
      for (int v = 0; v < lbs.rows(); ++v) {
        const Eigen::Vector3d p = db.template_mesh.vertices.row(v).transpose();
        for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(db.skin_weights, v); it;
             ++it)
          lbs.row(v) += it.value() * (r[it.col()] * p + t[it.col()]).transpose();
      }
      pe.skinning_mm = 1000 * VertexError(lbs, m.vertices).first;
      skin += pe.skinning_mm / 1000;
    }
    report->heldout_pose_errors.push_back(std::move(pe));
  }
  if (!pose_test.empty()) {
    const double n = static_cast<double>(pose_test.size());
    report->heldout_pose_vertex_error_mm = 1000 * err / n;
    report->baseline_pose_vertex_error_mm = 1000 * base / n;
    report->max_pose_vertex_error_mm = 1000 * worst;
    if (db.skin_weights.size() > 0) report->skinning_pose_vertex_error_mm = 1000 * skin / n;
  }
  return absl::OkStatus();
}

// The held-out subjects' errors: each projected onto the first k components (k = 1 … available)
// and synthesized in the standard pose; and the RMS of their coefficients per component. Fills
// the report's shape figures.
absl::Status EvaluateHeldOutShapes(const Database& db, const ScapeModel& model,
                                   const ShapeDeformations& shapes, const ShapePca& pca,
                                   const std::vector<int>& shape_test, LearnReport* report) {
  const int available = pca.available;
  auto shape_model = std::make_shared<ScapeModel>(model);
  SCAPE_ASSIGN_OR_RETURN(auto shape_synth, Synthesizer::Create(shape_model));
  std::vector<double> by_k(available, 0.0);
  Eigen::VectorXd coeff_sq = Eigen::VectorXd::Zero(available);
  BodyParams params;
  params.body_pose = Eigen::VectorXd::Zero(model.skeleton.NumPoseDofs());
  BodyMesh out;
  for (int i : shape_test) {
    const Eigen::VectorXd coeff =
        (pca.edge_basis.transpose() *
         shapes.EdgesOf(shapes.Of(db.template_mesh.faces, db.meshes[i].vertices) - pca.mean))
            .cwiseQuotient(pca.coeff_stddev);
    coeff_sq += coeff.cwiseAbs2();
    for (int k = 1; k <= available; ++k) {
      params.betas = Eigen::VectorXd::Zero(available);
      params.betas.head(k) = coeff.head(k);
      SCAPE_RETURN_IF_ERROR(shape_synth->Synthesize(params, &out));
      by_k[k - 1] += VertexError(out.vertices, db.meshes[i].vertices).first;
    }
  }
  if (!shape_test.empty()) {
    for (double& e : by_k) e *= 1000.0 / shape_test.size();
    report->shape_error_by_components_mm = by_k;
    report->heldout_shape_vertex_error_mm = by_k[pca.chosen - 1];
    report->heldout_shape_coefficient_rms.resize(available);
    for (int c = 0; c < available; ++c)
      report->heldout_shape_coefficient_rms[c] = std::sqrt(coeff_sq[c] / shape_test.size());
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<ScapeModel> LearnScapeModel(const Database& db, const LearnOptions& options,
                                           LearnReport* report_out, const LearnProgress& progress) {
  const auto start = Clock::now();
  SCAPE_RETURN_IF_ERROR(options.Validate());
  SCAPE_RETURN_IF_ERROR(db.Validate());
  LearnReport report;
  const auto step_done = [&](const std::string& name, Clock::time_point t0) {
    report.step_seconds.emplace_back(name, Seconds(t0));
    CoreLog().info("learn: {} ({:.2f} s)", name, Seconds(t0));
  };
  const auto tick = [&](const std::string& step) {
    return [&progress, step](double f) {
      if (progress) progress(step, f);
    };
  };

  ScapeModel model;
  model.template_mesh = db.template_mesh;
  model.face_part = db.face_part;
  SCAPE_ASSIGN_OR_RETURN(model.skeleton, Skeleton::Create(db.joints));
  const Skeleton& skel = model.skeleton;
  const Faces& faces = db.template_mesh.faces;
  SCAPE_ASSIGN_OR_RETURN(const MeshSplit split, SplitMeshes(db, options.holdout_every));
  report.pose_meshes_train = static_cast<int>(split.pose_train.size());
  report.pose_meshes_heldout = static_cast<int>(split.pose_test.size());
  report.shape_meshes_train = static_cast<int>(split.shape_train.size());
  report.shape_meshes_heldout = static_cast<int>(split.shape_test.size());

  auto t0 = Clock::now();
  const auto parts = PartVertices(db);
  const std::vector<SkeletonPose> poses =
      PoseSetRotations(db, skel, parts, options.use_ground_truth_pose, &report.rotation_source);
  step_done(absl::StrCat("part rotations (", report.rotation_source, ")"), t0);

  t0 = Clock::now();
  AssignPoseJoints(db, skel, options.joints_per_face, &model);
  const FaceEdges x = Edges(faces, db.template_mesh.vertices);
  const double edge2 = x.rowwise().squaredNorm().mean() / 2.0;
  const auto all_pairs = AdjacentFacePairs(faces);
  SCAPE_RETURN_IF_ERROR(LearnPoseRegressors(db, poses, split.pose_train, x, all_pairs, edge2,
                                            options, &model, tick("pose deformations")));
  step_done(absl::StrCat("pose regressors from ", split.pose_train.size(), " poses"), t0);

  t0 = Clock::now();
  ShapeDeformations shapes;
  SCAPE_RETURN_IF_ERROR(shapes.Factor(model, x, all_pairs, edge2, options));
  const int ns = static_cast<int>(split.shape_train.size());
  Eigen::MatrixXd dmat(9 * static_cast<Eigen::Index>(model.NumFaces()), ns);
  const auto shape_tick = tick("shape deformations");
  for (int s = 0; s < ns; ++s) {
    dmat.col(s) = shapes.Of(faces, db.meshes[split.shape_train[s]].vertices);
    shape_tick((s + 1.0) / ns);
  }
  step_done(absl::StrCat("shape deformations of ", ns, " subjects"), t0);

  t0 = Clock::now();
  ShapePca pca = LearnShapePca(shapes, std::move(dmat), options);
  report.components = pca.chosen;
  report.explained_variance = pca.explained_variance;
  step_done(absl::StrCat("shape PCA: ", pca.chosen, " of ", pca.available, " components explain ",
                         100 * report.explained_variance, "%"),
            t0);

  model.shape_mean = pca.mean;
  model.shape_basis = pca.basis;
  model.shape_stddev = pca.stddev;
  model.metadata["source"] = db.source;
  model.metadata["database"] = db.name;
  model.metadata["learned_by"] = "scape learn (SCAPE, Anguelov et al. 2005)";
  model.metadata["pose_meshes"] = std::to_string(split.pose_train.size());
  model.metadata["shape_meshes"] = std::to_string(ns);
  model.metadata["rotation_source"] = report.rotation_source;
  SCAPE_RETURN_IF_ERROR(BuildJointRegressor(&model));

  t0 = Clock::now();
  SCAPE_RETURN_IF_ERROR(EvaluateHeldOutPoses(db, model, poses, parts, split.pose_test,
                                             options.joints_per_face, &report));
  SCAPE_RETURN_IF_ERROR(EvaluateHeldOutShapes(db, model, shapes, pca, split.shape_test, &report));
  step_done("evaluation on held-out meshes", t0);

  // The saved model keeps the chosen components.
  model.shape_basis = model.shape_basis.leftCols(pca.chosen).eval();
  model.shape_stddev = model.shape_stddev.head(pca.chosen).eval();
  SCAPE_RETURN_IF_ERROR(model.Validate());
  report.seconds = Seconds(start);
  if (report_out != nullptr) *report_out = report;
  return model;
}

}  // namespace scape
