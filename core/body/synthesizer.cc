#include "core/body/synthesizer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/MetisSupport>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include "absl/strings/str_cat.h"
#include "core/body/rotation.h"
#include "core/util/status_macros.h"

namespace scape {

absl::Status SynthesizerOptions::Validate() const {
  if (precision != SynthesisPrecision::kDouble && precision != SynthesisPrecision::kFloat) {
    return absl::InvalidArgumentError("SynthesizerOptions.precision: unknown value");
  }
  if (ordering != FillOrdering::kAmd && ordering != FillOrdering::kMetis) {
    return absl::InvalidArgumentError("SynthesizerOptions.ordering: unknown value");
  }
  return absl::OkStatus();
}

class Synthesizer::Kernel {
 public:
  virtual ~Kernel() = default;
  virtual void Run(const ScapeModel& model, const SkeletonPose& pose, const Eigen::VectorXd& betas,
                   const Eigen::Vector3d& transl, BodyMesh* out) const = 0;
  virtual int64_t FactorNonZeros() const = 0;
};

namespace {

std::atomic<uint64_t> next_kernel_id{1};

using SparseD = Eigen::SparseMatrix<double>;

// Normal matrix GᵀG of the edge operator with vertex `pin` removed (indices above it shift down).
SparseD EdgeNormalMatrix(const Faces& faces, int num_vertices, int pin) {
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(static_cast<size_t>(faces.rows()) * 8);
  auto reduced = [pin](int v) { return v < pin ? v : v - 1; };
  for (Eigen::Index f = 0; f < faces.rows(); ++f) {
    const int v0 = faces(f, 0);
    for (int e = 1; e <= 2; ++e) {
      const int v = faces(f, e);
      // Edge row: +1 at v, −1 at v0; its outer product adds to (v,v), (v0,v0), −(v,v0), −(v0,v).
      if (v != pin) t.emplace_back(reduced(v), reduced(v), 1.0);
      if (v0 != pin) t.emplace_back(reduced(v0), reduced(v0), 1.0);
      if (v != pin && v0 != pin) {
        t.emplace_back(reduced(v), reduced(v0), -1.0);
        t.emplace_back(reduced(v0), reduced(v), -1.0);
      }
    }
  }
  SparseD a(num_vertices - 1, num_vertices - 1);
  a.setFromTriplets(t.begin(), t.end());
  return a;
}

template <typename S>
struct Scratch {
  uint64_t owner = 0;
  std::vector<S>
      edges;  // 6 × #F target edges e_{k,2}, e_{k,3}, structure of arrays, internal face order
  std::vector<S> rhs;  // (n + 1) × 3 interleaved, permuted order; slot n collects the pinned vertex
  std::vector<S> gather;  // 3 × (largest supernode's rows below its diagonal block)
  std::vector<Eigen::Matrix<S, 3, 3, Eigen::RowMajor>> part_rot;  // #J world_from_part rotations
  std::vector<S> twist;                                           // 3 × #J joint twists
  std::vector<S> betas;                                           // K, zero-padded
};

// Faces with the same part and the same pose joints: within a run R_p and the twist features are
// constant, so the per-face work is plain arithmetic on arrays.
struct FaceRun {
  int begin = 0, end = 0;  // internal face indices
  int part = 0;
  int cols = 1;  // 1 + 3·(number of pose joints)
  int joints[kMaxPoseJointsPerFace] = {};
  size_t m_offset = 0;  // start of the run's regressor block in m_
};

// A supernode of the Cholesky factor: columns [c0, c1) sharing the rows `rows` below the diagonal
// block, stored dense: the (w + nb) × w block column-major at `offset` (diagonal block upper part
// 0).
struct Supernode {
  int c0 = 0, c1 = 0;
  int row_begin = 0, row_end = 0;  // into below_rows_
  size_t offset = 0;
};

template <typename S>
class KernelImpl final : public Synthesizer::Kernel {
 public:
  static absl::StatusOr<std::unique_ptr<KernelImpl>> Create(const ScapeModel& model,
                                                            FillOrdering ordering);

  void Run(const ScapeModel& model, const SkeletonPose& pose, const Eigen::VectorXd& betas,
           const Eigen::Vector3d& transl, BodyMesh* out) const override;
  int64_t FactorNonZeros() const override { return factor_nnz_; }

 private:
  template <typename Ordering>
  absl::Status Factor(const SparseD& a);
  void FaceEdges(const std::vector<Eigen::Matrix<S, 3, 3, Eigen::RowMajor>>& part_rot,
                 const S* twist, const S* betas, S* edges) const;
  void Solve(S* x, S* gather) const;

  uint64_t id_ = next_kernel_id++;
  int num_vertices_ = 0;
  int num_faces_ = 0;
  int num_betas_ = 0;
  int n_ = 0;              // unknowns: #V − 1
  std::vector<int> slot_;  // #V, permuted unknown index of each vertex; the pinned vertex gets n_
  std::vector<FaceRun> runs_;
  std::vector<int> face_slot_;  // 3 × #F internal order: slots of each face's corners
  // Per run, per row (e, r) of M_{k,e} = W_k contracted with x_{k,e}, per feature i: an array over
  // the run's faces. Edge q_{k,e} = M_{k,e} · [1, r_a, r_b, …].
  std::vector<S> m_;
  std::vector<S> shape_mean_;  // 9 × #F, entry c of face f at c·#F + f
  std::vector<S>
      shape_basis_;  // K × 9 × #F, basis·diag(σ), component b entry c of f at (9b + c)·#F + f
  // Supernodal Cholesky factor.
  std::vector<Supernode> supernodes_;
  std::vector<int> below_rows_;
  std::vector<S> blocks_;
  int max_below_ = 0;
  int64_t factor_nnz_ = 0;
  // Placement.
  std::vector<int> root_vertices_;
  Eigen::Vector3d root_centroid_ = Eigen::Vector3d::Zero();
};

template <typename S>
absl::StatusOr<std::unique_ptr<KernelImpl<S>>> KernelImpl<S>::Create(const ScapeModel& model,
                                                                     FillOrdering ordering) {
  auto k = std::make_unique<KernelImpl<S>>();
  const TriMesh& tm = model.template_mesh;
  const int nf = tm.NumFaces();
  k->num_vertices_ = tm.NumVertices();
  k->num_faces_ = nf;
  k->num_betas_ = model.NumBetas();
  k->n_ = k->num_vertices_ - 1;

  const SparseD a = EdgeNormalMatrix(tm.faces, k->num_vertices_, /*pin=*/0);
  switch (ordering) {
    case FillOrdering::kAmd:
      SCAPE_RETURN_IF_ERROR(k->template Factor<Eigen::AMDOrdering<int>>(a));
      break;
    case FillOrdering::kMetis:
      SCAPE_RETURN_IF_ERROR(k->template Factor<Eigen::MetisOrdering<int>>(a));
      break;
  }

  // Internal face order: by part, then by pose joint list, then by original index.
  auto joints_of = [&](int f) {
    return std::vector<int>(model.pose_joints.begin() + model.pose_joint_offsets[f],
                            model.pose_joints.begin() + model.pose_joint_offsets[f + 1]);
  };
  std::vector<int> order(nf);
  for (int f = 0; f < nf; ++f) order[f] = f;
  std::stable_sort(order.begin(), order.end(), [&](int x, int y) {
    if (model.face_part[x] != model.face_part[y]) return model.face_part[x] < model.face_part[y];
    return joints_of(x) < joints_of(y);
  });
  for (int i = 0; i < nf;) {
    FaceRun run;
    run.begin = i;
    run.part = model.face_part[order[i]];
    const std::vector<int> js = joints_of(order[i]);
    run.cols = 1 + 3 * static_cast<int>(js.size());
    std::copy(js.begin(), js.end(), run.joints);
    while (i < nf && model.face_part[order[i]] == run.part && joints_of(order[i]) == js) ++i;
    run.end = i;
    k->runs_.push_back(run);
  }
  size_t total = 0;
  for (FaceRun& run : k->runs_) {
    run.m_offset = total;
    total += static_cast<size_t>(6 * run.cols) * (run.end - run.begin);
  }
  k->m_.resize(total);
  k->face_slot_.resize(3 * static_cast<size_t>(nf));
  k->shape_mean_.resize(9 * static_cast<size_t>(nf));
  k->shape_basis_.resize(9 * static_cast<size_t>(nf) * k->num_betas_);
  for (const FaceRun& run : k->runs_) {
    const int len = run.end - run.begin;
    for (int i = run.begin; i < run.end; ++i) {
      const int f = order[i];
      for (int c = 0; c < 3; ++c) k->face_slot_[3 * i + c] = k->slot_[tm.faces(f, c)];
      for (int c = 0; c < 9; ++c) {
        k->shape_mean_[c * static_cast<size_t>(nf) + i] =
            static_cast<S>(model.shape_mean[9 * f + c]);
        for (int b = 0; b < k->num_betas_; ++b) {
          k->shape_basis_[(9 * static_cast<size_t>(b) + c) * nf + i] =
              static_cast<S>(model.shape_basis(9 * f + c, b) * model.shape_stddev[b]);
        }
      }
      // Contract the face's pose regressor with its template edges: q_{k,e} = Q_k x_{k,e} = M_{k,e}
      // t.
      const double* w = model.pose_coeffs.data() + model.PoseCoeffOffset(f);
      const Eigen::Vector3d x0 = tm.vertices.row(tm.faces(f, 0));
      for (int e = 0; e < 2; ++e) {
        const Eigen::Vector3d x = tm.vertices.row(tm.faces(f, e + 1)).transpose() - x0;
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < run.cols; ++c) {
            double s = 0;
            for (int d = 0; d < 3; ++d) s += w[(3 * r + d) * run.cols + c] * x[d];
            k->m_[run.m_offset + static_cast<size_t>((e * 3 + r) * run.cols + c) * len +
                  (i - run.begin)] = static_cast<S>(s);
          }
        }
      }
    }
  }

  std::vector<char> is_root(k->num_vertices_, 0);
  for (int f = 0; f < nf; ++f) {
    if (model.face_part[f] == 0) {
      for (int c = 0; c < 3; ++c) is_root[tm.faces(f, c)] = 1;
    }
  }
  for (int v = 0; v < k->num_vertices_; ++v) {
    if (is_root[v]) {
      k->root_vertices_.push_back(v);
      k->root_centroid_ += tm.vertices.row(v).transpose();
    }
  }
  if (k->root_vertices_.empty()) {
    return absl::InvalidArgumentError("face_part: the root part has no triangles");
  }
  k->root_centroid_ /= static_cast<double>(k->root_vertices_.size());
  return k;
}

template <typename S>
template <typename Ordering>
absl::Status KernelImpl<S>::Factor(const SparseD& a) {
  Eigen::SimplicialLLT<SparseD, Eigen::Lower, Ordering> llt;
  llt.compute(a);
  if (llt.info() != Eigen::Success) {
    return absl::InvalidArgumentError(
        "template_mesh: the synthesis system is singular (is the mesh connected?)");
  }
  const SparseD l = llt.matrixL();
  const auto& perm = llt.permutationP().indices();
  slot_.assign(num_vertices_, n_);
  for (int v = 1; v < num_vertices_; ++v) slot_[v] = perm.size() > 0 ? perm[v - 1] : v - 1;
  factor_nnz_ = l.nonZeros() - n_;

  // Rows of each column (ascending; the diagonal first).
  std::vector<std::vector<int>> rows(n_);
  std::vector<std::vector<double>> vals(n_);
  for (int j = 0; j < n_; ++j) {
    for (SparseD::InnerIterator it(l, j); it; ++it) {
      rows[j].push_back(static_cast<int>(it.row()));
      vals[j].push_back(it.value());
    }
    if (rows[j].empty() || rows[j][0] != j)
      return absl::InternalError("Cholesky factor lacks a diagonal");
  }
  // Fundamental supernodes: column j + 1 joins j's when j's pattern is {j} ∪ pattern(j + 1).
  constexpr int kMaxWidth = 96;
  supernodes_.clear();
  below_rows_.clear();
  blocks_.clear();
  max_below_ = 0;
  for (int c0 = 0; c0 < n_;) {
    int c1 = c0 + 1;
    while (c1 < n_ && c1 - c0 < kMaxWidth && rows[c1 - 1].size() == rows[c1].size() + 1 &&
           rows[c1 - 1][1] == c1 &&
           std::equal(rows[c1].begin(), rows[c1].end(), rows[c1 - 1].begin() + 1)) {
      ++c1;
    }
    const int w = c1 - c0;
    Supernode sn;
    sn.c0 = c0;
    sn.c1 = c1;
    sn.row_begin = static_cast<int>(below_rows_.size());
    // Rows below the diagonal block: those of the last column after its diagonal.
    below_rows_.insert(below_rows_.end(), rows[c1 - 1].begin() + 1, rows[c1 - 1].end());
    sn.row_end = static_cast<int>(below_rows_.size());
    const int nb = sn.row_end - sn.row_begin;
    max_below_ = std::max(max_below_, nb);
    sn.offset = blocks_.size();
    const int height = w + nb;
    blocks_.resize(blocks_.size() + static_cast<size_t>(height) * w, S(0));
    for (int jj = 0; jj < w; ++jj) {
      const int j = c0 + jj;
      // Column j holds rows j..c1-1 (diagonal block) then the below rows, in order.
      for (size_t p = 0; p < rows[j].size(); ++p) {
        const int r = rows[j][p];
        const int local = r < c1 ? r - c0 : w + static_cast<int>(p) - (c1 - j);
        blocks_[sn.offset + static_cast<size_t>(jj) * height + local] = static_cast<S>(vals[j][p]);
      }
    }
    supernodes_.push_back(sn);
    c0 = c1;
  }
  return absl::OkStatus();
}

template <typename S>
void KernelImpl<S>::FaceEdges(const std::vector<Eigen::Matrix<S, 3, 3, Eigen::RowMajor>>& part_rot,
                              const S* twist, const S* betas, S* edges) const {
  constexpr int kChunk = 128;
  alignas(64) S d[9][kChunk];
  alignas(64) S q[6][kChunk];
  const size_t nf = static_cast<size_t>(num_faces_);
  for (const FaceRun& run : runs_) {
    const int len = run.end - run.begin;
    S t[1 + 3 * kMaxPoseJointsPerFace];
    t[0] = S(1);
    for (int i = 0; 3 * i + 1 < run.cols; ++i) {
      for (int c = 0; c < 3; ++c) t[1 + 3 * i + c] = twist[3 * run.joints[i] + c];
    }
    const Eigen::Matrix<S, 3, 3, Eigen::RowMajor>& r = part_rot[run.part];
    for (int c0 = run.begin; c0 < run.end; c0 += kChunk) {
      const int n = std::min(kChunk, run.end - c0);
      // Shape: d = μ + (U·diag σ)·β.
      for (int c = 0; c < 9; ++c) {
        const S* mean = &shape_mean_[c * nf + c0];
        for (int f = 0; f < n; ++f) d[c][f] = mean[f];
      }
      for (int b = 0; b < num_betas_; ++b) {
        const S beta = betas[b];
        if (beta == S(0)) continue;
        for (int c = 0; c < 9; ++c) {
          const S* u = &shape_basis_[(9 * static_cast<size_t>(b) + c) * nf + c0];
          for (int f = 0; f < n; ++f) d[c][f] += u[f] * beta;
        }
      }
      // Pose: q_e = M_e · t.
      const S* m = &m_[run.m_offset];
      const int local = c0 - run.begin;
      for (int row = 0; row < 6; ++row) {
        const S* m0 = m + static_cast<size_t>(row * run.cols) * len + local;
        for (int f = 0; f < n; ++f) q[row][f] = m0[f] * t[0];
        for (int i = 1; i < run.cols; ++i) {
          const S* mi = m + static_cast<size_t>(row * run.cols + i) * len + local;
          const S ti = t[i];
          for (int f = 0; f < n; ++f) q[row][f] += mi[f] * ti;
        }
      }
      // e_e = R_p · (D · q_e).
      S* out = edges + c0;
      for (int f = 0; f < n; ++f) {
        for (int e = 0; e < 2; ++e) {
          const S dq0 =
              d[0][f] * q[3 * e][f] + d[1][f] * q[3 * e + 1][f] + d[2][f] * q[3 * e + 2][f];
          const S dq1 =
              d[3][f] * q[3 * e][f] + d[4][f] * q[3 * e + 1][f] + d[5][f] * q[3 * e + 2][f];
          const S dq2 =
              d[6][f] * q[3 * e][f] + d[7][f] * q[3 * e + 1][f] + d[8][f] * q[3 * e + 2][f];
          out[(3 * e + 0) * nf + f] = r(0, 0) * dq0 + r(0, 1) * dq1 + r(0, 2) * dq2;
          out[(3 * e + 1) * nf + f] = r(1, 0) * dq0 + r(1, 1) * dq1 + r(1, 2) * dq2;
          out[(3 * e + 2) * nf + f] = r(2, 0) * dq0 + r(2, 1) * dq1 + r(2, 2) * dq2;
        }
      }
    }
  }
}

template <typename S>
void KernelImpl<S>::Solve(S* x, S* g) const {
  // Supernodes narrower than this update their rows in place; wider ones go through dense blocks.
  constexpr int kDenseWidth = 4;
  // Forward: L z = b, supernode by supernode.
  for (const Supernode& sn : supernodes_) {
    const int w = sn.c1 - sn.c0, nb = sn.row_end - sn.row_begin, h = w + nb;
    const S* blk = &blocks_[sn.offset];
    S* xb = x + 3 * sn.c0;
    for (int jj = 0; jj < w; ++jj) {
      const S* col = blk + static_cast<size_t>(jj) * h;
      const S inv = S(1) / col[jj];
      const S z0 = xb[3 * jj] * inv, z1 = xb[3 * jj + 1] * inv, z2 = xb[3 * jj + 2] * inv;
      xb[3 * jj] = z0;
      xb[3 * jj + 1] = z1;
      xb[3 * jj + 2] = z2;
      for (int ii = jj + 1; ii < w; ++ii) {
        xb[3 * ii] -= col[ii] * z0;
        xb[3 * ii + 1] -= col[ii] * z1;
        xb[3 * ii + 2] -= col[ii] * z2;
      }
    }
    if (nb == 0) continue;
    const int* rows = &below_rows_[sn.row_begin];
    if (w < kDenseWidth) {
      // Narrow supernode: update the rows below directly, column by column.
      for (int jj = 0; jj < w; ++jj) {
        const S* col = blk + static_cast<size_t>(jj) * h + w;
        const S z0 = xb[3 * jj], z1 = xb[3 * jj + 1], z2 = xb[3 * jj + 2];
        for (int r = 0; r < nb; ++r) {
          S* xr = x + 3 * rows[r];
          xr[0] -= col[r] * z0;
          xr[1] -= col[r] * z1;
          xr[2] -= col[r] * z2;
        }
      }
      continue;
    }
    S* g0 = g;
    S* g1 = g + nb;
    S* g2 = g + 2 * nb;
    std::fill(g, g + 3 * nb, S(0));
    for (int jj = 0; jj < w; ++jj) {
      const S* col = blk + static_cast<size_t>(jj) * h + w;
      const S z0 = xb[3 * jj], z1 = xb[3 * jj + 1], z2 = xb[3 * jj + 2];
      for (int r = 0; r < nb; ++r) {
        g0[r] += col[r] * z0;
        g1[r] += col[r] * z1;
        g2[r] += col[r] * z2;
      }
    }
    for (int r = 0; r < nb; ++r) {
      S* xr = x + 3 * rows[r];
      xr[0] -= g0[r];
      xr[1] -= g1[r];
      xr[2] -= g2[r];
    }
  }
  // Backward: Lᵀ y = z, supernodes in reverse.
  for (auto it = supernodes_.rbegin(); it != supernodes_.rend(); ++it) {
    const Supernode& sn = *it;
    const int w = sn.c1 - sn.c0, nb = sn.row_end - sn.row_begin, h = w + nb;
    const S* blk = &blocks_[sn.offset];
    S* xb = x + 3 * sn.c0;
    if (nb > 0 && w < kDenseWidth) {
      const int* rows = &below_rows_[sn.row_begin];
      for (int jj = 0; jj < w; ++jj) {
        const S* col = blk + static_cast<size_t>(jj) * h + w;
        S s0 = 0, s1 = 0, s2 = 0;
        for (int r = 0; r < nb; ++r) {
          const S* xr = x + 3 * rows[r];
          s0 += col[r] * xr[0];
          s1 += col[r] * xr[1];
          s2 += col[r] * xr[2];
        }
        xb[3 * jj] -= s0;
        xb[3 * jj + 1] -= s1;
        xb[3 * jj + 2] -= s2;
      }
    } else if (nb > 0) {
      S* g0 = g;
      S* g1 = g + nb;
      S* g2 = g + 2 * nb;
      const int* rows = &below_rows_[sn.row_begin];
      for (int r = 0; r < nb; ++r) {
        const S* xr = x + 3 * rows[r];
        g0[r] = xr[0];
        g1[r] = xr[1];
        g2[r] = xr[2];
      }
      for (int jj = 0; jj < w; ++jj) {
        const S* col = blk + static_cast<size_t>(jj) * h + w;
        S s0 = 0, s1 = 0, s2 = 0;
#pragma omp simd reduction(+ : s0, s1, s2)
        for (int r = 0; r < nb; ++r) {
          s0 += col[r] * g0[r];
          s1 += col[r] * g1[r];
          s2 += col[r] * g2[r];
        }
        xb[3 * jj] -= s0;
        xb[3 * jj + 1] -= s1;
        xb[3 * jj + 2] -= s2;
      }
    }
    for (int jj = w - 1; jj >= 0; --jj) {
      const S* col = blk + static_cast<size_t>(jj) * h;
      S s0 = 0, s1 = 0, s2 = 0;
#pragma omp simd reduction(+ : s0, s1, s2)
      for (int ii = jj + 1; ii < w; ++ii) {
        s0 += col[ii] * xb[3 * ii];
        s1 += col[ii] * xb[3 * ii + 1];
        s2 += col[ii] * xb[3 * ii + 2];
      }
      const S inv = S(1) / col[jj];
      xb[3 * jj] = (xb[3 * jj] - s0) * inv;
      xb[3 * jj + 1] = (xb[3 * jj + 1] - s1) * inv;
      xb[3 * jj + 2] = (xb[3 * jj + 2] - s2) * inv;
    }
  }
}

template <typename S>
void KernelImpl<S>::Run(const ScapeModel& model, const SkeletonPose& pose,
                        const Eigen::VectorXd& params_betas, const Eigen::Vector3d& transl,
                        BodyMesh* out) const {
  thread_local Scratch<S> scratch;
  if (scratch.owner != id_) {
    scratch = Scratch<S>();
    scratch.owner = id_;
    scratch.edges.resize(6 * static_cast<size_t>(num_faces_));
    scratch.rhs.resize(3 * static_cast<size_t>(n_ + 1));
    scratch.gather.resize(3 * static_cast<size_t>(max_below_ + 1));
    scratch.part_rot.resize(model.skeleton.NumJoints());
    scratch.twist.resize(3 * static_cast<size_t>(model.skeleton.NumJoints()));
    scratch.betas.resize(num_betas_);
  }

  const Skeleton& skel = model.skeleton;
  const int nj = skel.NumJoints();
  auto& part_rot = scratch.part_rot;
  S* twist = scratch.twist.data();
  std::fill(scratch.twist.begin(), scratch.twist.end(), S(0));
  for (int j = 0; j < nj; ++j) {
    part_rot[j] = pose.world_rotations[j].cast<S>();
    if (j > 0) {
      const Eigen::Vector3d r = MatrixToAxisAngle(pose.local_rotations[j]);
      for (int c = 0; c < 3; ++c) twist[3 * j + c] = static_cast<S>(r[c]);
    }
  }
  std::vector<S>& betas = scratch.betas;
  std::fill(betas.begin(), betas.end(), S(0));
  for (int b = 0; b < params_betas.size(); ++b) betas[b] = static_cast<S>(params_betas[b]);

  // Target edges, then their scatter Gᵀe into the permuted right-hand side.
  S* edges = scratch.edges.data();
  FaceEdges(part_rot, twist, betas.data(), edges);
  S* rhs = scratch.rhs.data();
  std::fill(scratch.rhs.begin(), scratch.rhs.end(), S(0));
  const size_t nf = static_cast<size_t>(num_faces_);
  for (size_t f = 0; f < nf; ++f) {
    S* r0 = rhs + 3 * face_slot_[3 * f];
    S* r1 = rhs + 3 * face_slot_[3 * f + 1];
    S* r2 = rhs + 3 * face_slot_[3 * f + 2];
    for (int c = 0; c < 3; ++c) {
      const S e1 = edges[c * nf + f], e2 = edges[(3 + c) * nf + f];
      r1[c] += e1;
      r2[c] += e2;
      r0[c] -= e1 + e2;
    }
  }
  Solve(rhs, scratch.gather.data());
  rhs[3 * n_] = rhs[3 * n_ + 1] = rhs[3 * n_ + 2] = S(0);  // the pinned vertex

  // Place: the root part's centroid goes to world_from_body · (template root centroid).
  out->vertices.resize(num_vertices_, 3);
  for (int v = 0; v < num_vertices_; ++v) {
    const S* y = rhs + 3 * slot_[v];
    out->vertices(v, 0) = y[0];
    out->vertices(v, 1) = y[1];
    out->vertices(v, 2) = y[2];
  }
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (int v : root_vertices_) centroid += out->vertices.row(v).transpose();
  centroid /= static_cast<double>(root_vertices_.size());
  const Eigen::Vector3d root_rest = skel.joint(0).rest_position;
  const Eigen::Vector3d target =
      pose.world_rotations[0] * (root_centroid_ - root_rest) + root_rest + transl;
  out->vertices.rowwise() += (target - centroid).transpose();
  out->joints = model.joint_regressor * out->vertices;
}

}  // namespace

Synthesizer::Synthesizer(std::shared_ptr<const ScapeModel> model, const SynthesizerOptions& options)
    : model_(std::move(model)), options_(options) {}

Synthesizer::~Synthesizer() = default;

absl::StatusOr<std::unique_ptr<Synthesizer>> Synthesizer::Create(
    std::shared_ptr<const ScapeModel> model, const SynthesizerOptions& options) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  if (model == nullptr) return absl::InvalidArgumentError("Synthesizer: no model");
  SCAPE_RETURN_IF_ERROR(model->Validate());
  std::unique_ptr<Synthesizer> s(new Synthesizer(model, options));
  if (options.precision == SynthesisPrecision::kDouble) {
    SCAPE_ASSIGN_OR_RETURN(s->kernel_, KernelImpl<double>::Create(*model, options.ordering));
  } else {
    SCAPE_ASSIGN_OR_RETURN(s->kernel_, KernelImpl<float>::Create(*model, options.ordering));
  }
  return s;
}

absl::Status Synthesizer::Synthesize(const BodyParams& params, BodyMesh* out) const {
  SCAPE_RETURN_IF_ERROR(model_->skeleton.CheckParams(params, model_->NumBetas()));
  kernel_->Run(*model_, model_->skeleton.Pose(params), params.betas, params.transl, out);
  return absl::OkStatus();
}

absl::Status Synthesizer::SynthesizeFromPose(const SkeletonPose& pose, const Eigen::VectorXd& betas,
                                             const Eigen::Vector3d& transl, BodyMesh* out) const {
  const int nj = model_->skeleton.NumJoints();
  if (static_cast<int>(pose.world_rotations.size()) != nj ||
      static_cast<int>(pose.local_rotations.size()) != nj)
    return absl::InvalidArgumentError(absl::StrCat("pose: expected rotations of ", nj, " parts"));
  if (betas.size() > model_->NumBetas())
    return absl::InvalidArgumentError(
        absl::StrCat("betas: ", betas.size(), " values, the model has ", model_->NumBetas()));
  if (!betas.allFinite() || !transl.allFinite())
    return absl::InvalidArgumentError("betas or transl: not finite");
  for (int j = 0; j < nj; ++j)
    if (!pose.world_rotations[j].allFinite() || !pose.local_rotations[j].allFinite())
      return absl::InvalidArgumentError(absl::StrCat("pose: rotation of part ", j, " not finite"));
  kernel_->Run(*model_, pose, betas, transl, out);
  return absl::OkStatus();
}

int64_t Synthesizer::FactorNonZeros() const { return kernel_->FactorNonZeros(); }

}  // namespace scape
