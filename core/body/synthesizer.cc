#include "core/body/synthesizer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/MetisSupport>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include "absl/strings/str_cat.h"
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
                   const Eigen::MatrixXd& part_betas, const Eigen::Vector3d& transl,
                   BodyMesh* out) const = 0;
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

// One vertex of the three interleaved right-hand sides: x, y, z and a zero pad in one SIMD register
// (a GCC/Clang vector: building one from three scalars stays in registers).
template <typename S>
struct Row4Of;
template <>
struct Row4Of<float> {
  typedef float type __attribute__((vector_size(16)));
};
template <>
struct Row4Of<double> {
  typedef double type __attribute__((vector_size(32)));
};
template <typename S>
using Row4 = typename Row4Of<S>::type;

// Rows of a supernode handled together by the dense kernels: one 64-byte vector.
template <typename S>
inline constexpr int kLanes = 64 / static_cast<int>(sizeof(S));

template <typename S>
struct Scratch {
  uint64_t owner = 0;
  std::vector<Row4<S>> x;  // n + 1 rows, permuted order; row n: the pinned vertex, then 0 (pads)
  std::vector<S> soa;  // 3 × (the tallest supernode's rows, at least kMaxWidth): x, y, z planes
  std::vector<Eigen::Matrix<S, 3, 3, Eigen::RowMajor>> part_rot;  // #J world_from_part rotations
  std::vector<S> features;  // kPoseFeaturesPerJoint × #J: each joint's PoseFeatures
  std::vector<S> betas;     // #J × K, part j's betas at j·K, zero-padded
  // The per-face terms of the last call, kept for the next: a refinement step or a tracked frame
  // changes one joint angle, or none of the betas, so most of them are the same. `shape` is
  // D = μ + (U·diag σ)·β_part (9 × #F, entry c of internal face f at c·#F + f) for `shape_betas`;
  // `pose` is q_e = M_e · t (6 × #F, row at row·#F + f) for the faces of run i, valid when
  // `run_t` (kRunFeatures per run) holds that run's t bit for bit.
  std::vector<S> shape, pose, shape_betas, run_t;
  std::vector<uint8_t> run_valid;
  bool shape_valid = false;
};

// Faces with the same part and the same pose joints: within a run R_p and the pose features are
// constant, so the per-face work is plain arithmetic on arrays.
struct FaceRun {
  int begin = 0, end = 0;  // internal face indices
  int part = 0;
  int cols = 1;  // 1 + 9·(number of pose joints): ScapeModel::NumPoseFeatures
  int joints[kMaxPoseJointsPerFace] = {};
  size_t m_offset = 0;  // start of the run's regressor block in m_
};

// The longest t = [1, pose features of the run's joints] of a run.
constexpr int kRunFeatures = 1 + kPoseFeaturesPerJoint * kMaxPoseJointsPerFace;

// A (relaxed) supernode of the Cholesky factor L: columns D = [c0, c1) and the rows B below them,
// with L_D its lower-triangular diagonal block and L_B the block below. It is stored as the
// h × w column-major block  [I − L_D⁻¹; L_B L_D⁻¹]  (w = |D|, h = w + |B|, explicit zeros where a
// relaxed supernode's columns lack a row), so that both triangular solves are plain matrix-vector
// products: forward  x_D ← L_D⁻¹ x_D,  x_B ← x_B − L_B L_D⁻¹ x_D  is  x_R −= block · x_D  over
// R = D ∪ B;  backward  x_D ← L_D⁻ᵀ (x_D − L_Bᵀ x_B)  is  x_D −= blockᵀ · x_R.
struct Supernode {
  int c0 = 0, c1 = 0;
  int row_begin = 0, row_end = 0;  // R in rows_: c0 … c1 − 1, then B (padded when dense)
  size_t offset = 0;               // of the block in blocks_
};

// Supernodes at least this wide go through the dense kernels on x, y, z planes (rows padded to
// kLanes); narrower ones go row by row on Row4s. No supernode is wider than kMaxWidth.
constexpr int kDenseWidth = 4;
constexpr int kMaxWidth = 96;

template <typename S>
class KernelImpl final : public Synthesizer::Kernel {
 public:
  static absl::StatusOr<std::unique_ptr<KernelImpl>> Create(const ScapeModel& model,
                                                            FillOrdering ordering);

  void Run(const ScapeModel& model, const SkeletonPose& pose, const Eigen::VectorXd& betas,
           const Eigen::MatrixXd& part_betas, const Eigen::Vector3d& transl,
           BodyMesh* out) const override;
  int64_t FactorNonZeros() const override { return factor_nnz_; }

 private:
  using Lanes = Eigen::Array<S, kLanes<S>, 1>;

  template <typename Ordering>
  absl::Status Factor(const SparseD& a);
  // Adds Gᵀe, the scatter of the target edges of every face, to x.
  // Recomputes only the shape and pose terms whose inputs changed since the last call (`scratch`).
  void AccumulateEdges(const std::vector<Eigen::Matrix<S, 3, 3, Eigen::RowMajor>>& part_rot,
                       const S* features, Scratch<S>* scratch, Row4<S>* x) const;
  void Solve(Row4<S>* x, S* soa) const;

  uint64_t id_ = next_kernel_id++;
  int num_vertices_ = 0;
  int num_faces_ = 0;
  int num_betas_ = 0;
  int n_ = 0;              // unknowns: #V − 1
  std::vector<int> slot_;  // #V, permuted unknown index of each vertex; the pinned vertex gets n_
  std::vector<FaceRun> runs_;
  std::vector<int> face_slot_;  // 3 × #F internal order: slots of each face's corners
  // Per run, per row (e, r) of M_{k,e} = W_k contracted with x_{k,e}, per feature i: an array over
  // the run's faces. Edge q_{k,e} = M_{k,e} · [1, vec(R_a − I), vec(R_b − I), …].
  std::vector<S> m_;
  std::vector<S> shape_mean_;  // 9 × #F, entry c of face f at c·#F + f
  // K × 9 × #F, basis·diag(σ), component b entry c of f at (9b + c)·#F + f.
  std::vector<S> shape_basis_;
  // Supernodal Cholesky factor.
  std::vector<Supernode> supernodes_;
  std::vector<int> rows_;  // dense supernodes' lists are padded to kLanes with row n_
  std::vector<S> blocks_;
  int max_height_ = 0;
  int64_t factor_nnz_ = 0;
  // Placement.
  std::vector<int> root_slots_;
  Eigen::Vector3d root_centroid_ = Eigen::Vector3d::Zero();
  // The joint regressor by slot: joint j's weights at [offsets[j], offsets[j + 1]), their sum.
  std::vector<int> regressor_offsets_, regressor_slots_;
  std::vector<double> regressor_weights_, regressor_sums_;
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
    run.cols = model.NumPoseFeatures(order[i]);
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
      k->root_slots_.push_back(k->slot_[v]);
      k->root_centroid_ += tm.vertices.row(v).transpose();
    }
  }
  if (k->root_slots_.empty()) {
    return absl::InvalidArgumentError("face_part: the root part has no triangles");
  }
  k->root_centroid_ /= static_cast<double>(k->root_slots_.size());
  const Eigen::SparseMatrix<double, Eigen::RowMajor>& jr = model.joint_regressor;
  k->regressor_offsets_.push_back(0);
  for (Eigen::Index j = 0; j < jr.outerSize(); ++j) {
    double sum = 0;
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(jr, j); it; ++it) {
      k->regressor_slots_.push_back(k->slot_[it.col()]);
      k->regressor_weights_.push_back(it.value());
      sum += it.value();
    }
    k->regressor_offsets_.push_back(static_cast<int>(k->regressor_slots_.size()));
    k->regressor_sums_.push_back(sum);
  }
  return k;
}

template <typename S>
template <typename Ordering>
absl::Status KernelImpl<S>::Factor(const SparseD& a) {
  const absl::Status singular = absl::InvalidArgumentError(
      "template_mesh: the synthesis system is singular (is the mesh connected?)");
  // The fill-reducing ordering, then a postorder of its elimination tree: a supernode's last child
  // comes right before it, so relaxed supernodes are contiguous column ranges.
  std::vector<int> order(n_);  // unknown i (vertex i + 1) goes to column order[i]
  {
    Eigen::SimplicialLLT<SparseD, Eigen::Lower, Ordering> llt(a);
    if (llt.info() != Eigen::Success) return singular;
    const SparseD l = llt.matrixL();
    const auto& perm = llt.permutationP().indices();
    std::vector<int> parent(n_, -1);
    std::vector<std::vector<int>> children(n_);
    for (int j = 0; j < n_; ++j) {
      SparseD::InnerIterator it(l, j);
      if (it && ++it) {
        parent[j] = static_cast<int>(it.row());
        children[parent[j]].push_back(j);
      }
    }
    std::vector<int> post_index(n_);
    int next = 0;
    std::vector<std::pair<int, size_t>> stack;
    for (int root = 0; root < n_; ++root) {
      if (parent[root] != -1) continue;
      stack.emplace_back(root, 0);
      while (!stack.empty()) {
        auto& [j, c] = stack.back();
        if (c < children[j].size()) {
          const int child = children[j][c++];
          stack.emplace_back(child, 0);
        } else {
          post_index[j] = next++;
          stack.pop_back();
        }
      }
    }
    for (int i = 0; i < n_; ++i) order[i] = post_index[perm.size() > 0 ? perm[i] : i];
  }
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> p(n_);
  for (int i = 0; i < n_; ++i) p.indices()[i] = order[i];
  SparseD ap;
  ap = a.template selfadjointView<Eigen::Lower>().twistedBy(p);
  Eigen::SimplicialLLT<SparseD, Eigen::Lower, Eigen::NaturalOrdering<int>> llt(ap);
  if (llt.info() != Eigen::Success) return singular;
  const SparseD l = llt.matrixL();
  slot_.assign(num_vertices_, n_);
  for (int v = 1; v < num_vertices_; ++v) slot_[v] = order[v - 1];
  factor_nnz_ = l.nonZeros() - n_;

  // Rows of each column (ascending; the diagonal first).
  std::vector<std::vector<int>> rows(n_);
  for (int j = 0; j < n_; ++j) {
    for (SparseD::InnerIterator it(l, j); it; ++it) rows[j].push_back(static_cast<int>(it.row()));
    if (rows[j].empty() || rows[j][0] != j)
      return absl::InternalError("Cholesky factor lacks a diagonal");
  }
  // Fundamental supernodes (column j + 1 joins j's when j's pattern is {j} ∪ pattern(j + 1)), each
  // merged into its parent when that is the next one and the explicit zeros stay few (the relaxed
  // amalgamation of CHOLMOD, with its default thresholds).
  struct Group {
    int c0, c1;
    int64_t nnz;  // true non-zeros, diagonal included
  };
  std::vector<Group> groups;
  for (int c0 = 0; c0 < n_;) {
    int c1 = c0 + 1;
    while (c1 < n_ && c1 - c0 < kMaxWidth && rows[c1 - 1].size() == rows[c1].size() + 1 &&
           rows[c1 - 1][1] == c1 &&
           std::equal(rows[c1].begin(), rows[c1].end(), rows[c1 - 1].begin() + 1)) {
      ++c1;
    }
    Group g{c0, c1, 0};
    for (int j = c0; j < c1; ++j) g.nnz += static_cast<int64_t>(rows[j].size());
    const int64_t nb = static_cast<int64_t>(rows[c1 - 1].size()) - 1;
    while (!groups.empty()) {
      const Group& s = groups.back();
      const std::vector<int>& last = rows[s.c1 - 1];
      if (s.c1 != g.c0 || last.size() < 2 || last[1] != g.c0) break;  // not g's child
      const int64_t w = g.c1 - s.c0;
      const int64_t stored = w * (w + 1) / 2 + w * nb;
      const double zeros = 1.0 - static_cast<double>(s.nnz + g.nnz) / static_cast<double>(stored);
      if (w > kMaxWidth ||
          !(w <= 4 || (w <= 16 && zeros < 0.8) || (w <= 48 && zeros < 0.1) || zeros < 0.05))
        break;
      g.c0 = s.c0;
      g.nnz += s.nnz;
      groups.pop_back();
    }
    groups.push_back(g);
    c0 = c1;
  }

  supernodes_.clear();
  rows_.clear();
  blocks_.clear();
  max_height_ = 0;
  std::vector<int> local(n_, -1);
  for (const Group& g : groups) {
    const int w = g.c1 - g.c0;
    Supernode sn;
    sn.c0 = g.c0;
    sn.c1 = g.c1;
    sn.row_begin = static_cast<int>(rows_.size());
    for (int r = g.c0; r < g.c1; ++r) rows_.push_back(r);
    // Rows below the diagonal block: those of the last column after its diagonal.
    rows_.insert(rows_.end(), rows[g.c1 - 1].begin() + 1, rows[g.c1 - 1].end());
    if (w >= kDenseWidth) {
      while ((rows_.size() - sn.row_begin) % kLanes<S> != 0) rows_.push_back(n_);
    }
    sn.row_end = static_cast<int>(rows_.size());
    const int h = sn.row_end - sn.row_begin;
    max_height_ = std::max(max_height_, h);
    for (int r = 0; r < h; ++r) {
      if (rows_[sn.row_begin + r] < n_) local[rows_[sn.row_begin + r]] = r;
    }
    Eigen::MatrixXd lj = Eigen::MatrixXd::Zero(h, w);
    for (int jj = 0; jj < w; ++jj) {
      for (SparseD::InnerIterator it(l, g.c0 + jj); it; ++it) {
        const int at = local[it.row()];
        if (at < jj) return absl::InternalError("Cholesky factor row outside its supernode");
        lj(at, jj) = it.value();
      }
    }
    for (int r = 0; r < h; ++r) {
      if (rows_[sn.row_begin + r] < n_) local[rows_[sn.row_begin + r]] = -1;
    }
    const Eigen::MatrixXd inv =
        lj.topRows(w).triangularView<Eigen::Lower>().solve(Eigen::MatrixXd::Identity(w, w));
    Eigen::MatrixXd block(h, w);
    block.topRows(w) = Eigen::MatrixXd::Identity(w, w) - inv;
    block.bottomRows(h - w) = lj.bottomRows(h - w) * inv;
    sn.offset = blocks_.size();
    blocks_.resize(blocks_.size() + static_cast<size_t>(h) * w);
    Eigen::Map<Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>>(&blocks_[sn.offset], h, w) =
        block.cast<S>();
    supernodes_.push_back(sn);
  }
  return absl::OkStatus();
}

template <typename S>
void KernelImpl<S>::AccumulateEdges(
    const std::vector<Eigen::Matrix<S, 3, 3, Eigen::RowMajor>>& part_rot, const S* features,
    Scratch<S>* scratch, Row4<S>* x) const {
  constexpr int kChunk = 128;
  constexpr int kF = kPoseFeaturesPerJoint;
  const size_t nf = static_cast<size_t>(num_faces_);
  S* d = scratch->shape.data();
  S* q = scratch->pose.data();
  const std::vector<S>& betas = scratch->betas;
  // Shape: D = μ + (U·diag σ)·β of each face's part, unless the betas are those of the last call.
  if (!scratch->shape_valid ||
      std::memcmp(betas.data(), scratch->shape_betas.data(), betas.size() * sizeof(S)) != 0) {
    for (const FaceRun& run : runs_) {
      const S* part_betas = betas.data() + static_cast<size_t>(run.part) * num_betas_;
      for (size_t c0 = run.begin; c0 < static_cast<size_t>(run.end); c0 += kChunk) {
        const size_t n = std::min<size_t>(kChunk, run.end - c0);
        for (int c = 0; c < 9; ++c) {
          const S* mean = &shape_mean_[c * nf + c0];
          S* dc = d + c * nf + c0;
          for (size_t f = 0; f < n; ++f) dc[f] = mean[f];
        }
        for (int b = 0; b < num_betas_; ++b) {
          const S beta = part_betas[b];
          if (beta == S(0)) continue;
          for (int c = 0; c < 9; ++c) {
            const S* u = &shape_basis_[(9 * static_cast<size_t>(b) + c) * nf + c0];
            S* dc = d + c * nf + c0;
            for (size_t f = 0; f < n; ++f) dc[f] += u[f] * beta;
          }
        }
      }
    }
    scratch->shape_betas = betas;
    scratch->shape_valid = true;
  }
  alignas(64) S e[6][kChunk];
  for (size_t ri = 0; ri < runs_.size(); ++ri) {
    const FaceRun& run = runs_[ri];
    const int len = run.end - run.begin;
    S t[kRunFeatures];
    t[0] = S(1);
    for (int i = 0; kF * i + 1 < run.cols; ++i) {
      for (int c = 0; c < kF; ++c) t[1 + kF * i + c] = features[kF * run.joints[i] + c];
    }
    // Pose: q_e = M_e · t, unless t is that of the last call.
    S* cached_t = &scratch->run_t[ri * kRunFeatures];
    if (!scratch->run_valid[ri] || std::memcmp(t, cached_t, run.cols * sizeof(S)) != 0) {
      const S* m = &m_[run.m_offset];
      for (int row = 0; row < 6; ++row) {
        const S* m0 = m + static_cast<size_t>(row * run.cols) * len;
        S* qr = q + row * nf + run.begin;
        for (int f = 0; f < len; ++f) qr[f] = m0[f] * t[0];
        for (int i = 1; i < run.cols; ++i) {
          const S* mi = m + static_cast<size_t>(row * run.cols + i) * len;
          const S ti = t[i];
          for (int f = 0; f < len; ++f) qr[f] += mi[f] * ti;
        }
      }
      std::memcpy(cached_t, t, run.cols * sizeof(S));
      scratch->run_valid[ri] = 1;
    }
    const Eigen::Matrix<S, 3, 3, Eigen::RowMajor>& r = part_rot[run.part];
    for (int c0 = run.begin; c0 < run.end; c0 += kChunk) {
      const int n = std::min(kChunk, run.end - c0);
      const S* dc[9];
      for (int c = 0; c < 9; ++c) dc[c] = d + c * nf + c0;
      const S* qr[6];
      for (int row = 0; row < 6; ++row) qr[row] = q + row * nf + c0;
      // e_e = R_p · (D · q_e).
      for (int f = 0; f < n; ++f) {
        for (int k = 0; k < 2; ++k) {
          const S q0 = qr[3 * k][f], q1 = qr[3 * k + 1][f], q2 = qr[3 * k + 2][f];
          const S dq0 = dc[0][f] * q0 + dc[1][f] * q1 + dc[2][f] * q2;
          const S dq1 = dc[3][f] * q0 + dc[4][f] * q1 + dc[5][f] * q2;
          const S dq2 = dc[6][f] * q0 + dc[7][f] * q1 + dc[8][f] * q2;
          e[3 * k + 0][f] = r(0, 0) * dq0 + r(0, 1) * dq1 + r(0, 2) * dq2;
          e[3 * k + 1][f] = r(1, 0) * dq0 + r(1, 1) * dq1 + r(1, 2) * dq2;
          e[3 * k + 2][f] = r(2, 0) * dq0 + r(2, 1) * dq1 + r(2, 2) * dq2;
        }
      }
      // Gᵀe: edge e_{k,j} = y_j − y_1 adds to corner j and subtracts from corner 1.
      const int* slots = &face_slot_[3 * static_cast<size_t>(c0)];
      for (int f = 0; f < n; ++f) {
        const Row4<S> e1{e[0][f], e[1][f], e[2][f], S(0)};
        const Row4<S> e2{e[3][f], e[4][f], e[5][f], S(0)};
        x[slots[3 * f + 1]] += e1;
        x[slots[3 * f + 2]] += e2;
        x[slots[3 * f]] -= e1 + e2;
      }
    }
  }
}

template <typename S>
void KernelImpl<S>::Solve(Row4<S>* x, S* soa) const {
  constexpr int kL = kLanes<S>;
  // Forward: L z = b, supernode by supernode: x_R −= block · x_D.
  for (const Supernode& sn : supernodes_) {
    const int w = sn.c1 - sn.c0, h = sn.row_end - sn.row_begin;
    const S* blk = &blocks_[sn.offset];
    const int* rows = &rows_[sn.row_begin];
    if (w < kDenseWidth) {
      Row4<S> z[kDenseWidth];
      for (int jj = 0; jj < w; ++jj) z[jj] = x[sn.c0 + jj];
      for (int r = 0; r < h; ++r) {
        Row4<S> a = blk[r] * z[0];
        for (int jj = 1; jj < w; ++jj) a += blk[static_cast<size_t>(jj) * h + r] * z[jj];
        x[rows[r]] -= a;
      }
      continue;
    }
    S* z0 = soa;
    S* z1 = soa + w;
    S* z2 = soa + 2 * w;
    for (int jj = 0; jj < w; ++jj) {
      const Row4<S> xj = x[sn.c0 + jj];
      z0[jj] = xj[0];
      z1[jj] = xj[1];
      z2[jj] = xj[2];
    }
    for (int r = 0; r < h; r += kL) {
      Lanes a0 = Lanes::Zero(), a1 = Lanes::Zero(), a2 = Lanes::Zero();
      for (int jj = 0; jj < w; ++jj) {
        const Lanes c = Eigen::Map<const Lanes>(blk + static_cast<size_t>(jj) * h + r);
        a0 += c * z0[jj];
        a1 += c * z1[jj];
        a2 += c * z2[jj];
      }
      for (int i = 0; i < kL; ++i) x[rows[r + i]] -= Row4<S>{a0[i], a1[i], a2[i], S(0)};
    }
  }
  // Backward: Lᵀ y = z, supernodes in reverse: x_D −= blockᵀ · x_R.
  for (auto it = supernodes_.rbegin(); it != supernodes_.rend(); ++it) {
    const Supernode& sn = *it;
    const int w = sn.c1 - sn.c0, h = sn.row_end - sn.row_begin;
    const S* blk = &blocks_[sn.offset];
    const int* rows = &rows_[sn.row_begin];
    if (w < kDenseWidth) {
      Row4<S> s[kDenseWidth] = {};
      for (int r = 0; r < h; ++r) {
        const Row4<S> xr = x[rows[r]];
        for (int jj = 0; jj < w; ++jj) s[jj] += blk[static_cast<size_t>(jj) * h + r] * xr;
      }
      for (int jj = 0; jj < w; ++jj) x[sn.c0 + jj] -= s[jj];
      continue;
    }
    S* g0 = soa;
    S* g1 = soa + h;
    S* g2 = soa + 2 * h;
    for (int r = 0; r < h; ++r) {
      const Row4<S> xr = x[rows[r]];
      g0[r] = xr[0];
      g1[r] = xr[1];
      g2[r] = xr[2];
    }
    for (int jj = 0; jj < w; ++jj) {
      const S* col = blk + static_cast<size_t>(jj) * h;
      Lanes s0 = Lanes::Zero(), s1 = Lanes::Zero(), s2 = Lanes::Zero();
      for (int r = 0; r < h; r += kL) {
        const Lanes c = Eigen::Map<const Lanes>(col + r);
        s0 += c * Eigen::Map<const Lanes>(g0 + r);
        s1 += c * Eigen::Map<const Lanes>(g1 + r);
        s2 += c * Eigen::Map<const Lanes>(g2 + r);
      }
      x[sn.c0 + jj] -= Row4<S>{s0.sum(), s1.sum(), s2.sum(), S(0)};
    }
  }
}

template <typename S>
void KernelImpl<S>::Run(const ScapeModel& model, const SkeletonPose& pose,
                        const Eigen::VectorXd& params_betas, const Eigen::MatrixXd& part_betas,
                        const Eigen::Vector3d& transl, BodyMesh* out) const {
  thread_local Scratch<S> scratch;
  if (scratch.owner != id_) {
    scratch = Scratch<S>();
    scratch.owner = id_;
    scratch.x.resize(static_cast<size_t>(n_ + 1));
    scratch.soa.resize(3 * static_cast<size_t>(std::max(max_height_, kMaxWidth)));
    scratch.part_rot.resize(model.skeleton.NumJoints());
    scratch.features.resize(kPoseFeaturesPerJoint *
                            static_cast<size_t>(model.skeleton.NumJoints()));
    scratch.betas.resize(static_cast<size_t>(num_betas_) * model.skeleton.NumJoints());
    scratch.shape.resize(9 * static_cast<size_t>(num_faces_));
    scratch.pose.resize(6 * static_cast<size_t>(num_faces_));
    scratch.run_t.resize(kRunFeatures * runs_.size());
    scratch.run_valid.assign(runs_.size(), 0);
  }

  const Skeleton& skel = model.skeleton;
  const int nj = skel.NumJoints();
  auto& part_rot = scratch.part_rot;
  S* features = scratch.features.data();
  std::fill(scratch.features.begin(), scratch.features.end(), S(0));
  for (int j = 0; j < nj; ++j) {
    part_rot[j] = pose.world_rotations[j].cast<S>();
    if (j > 0) {
      double f[kPoseFeaturesPerJoint];
      PoseFeatures(pose.local_rotations[j], f);
      for (int c = 0; c < kPoseFeaturesPerJoint; ++c)
        features[kPoseFeaturesPerJoint * j + c] = static_cast<S>(f[c]);
    }
  }
  std::vector<S>& betas = scratch.betas;
  std::fill(betas.begin(), betas.end(), S(0));
  for (int j = 0; j < nj; ++j) {
    S* to = betas.data() + static_cast<size_t>(j) * num_betas_;
    if (part_betas.size() > 0) {
      for (int b = 0; b < part_betas.cols(); ++b) to[b] = static_cast<S>(part_betas(j, b));
    } else {
      for (int b = 0; b < params_betas.size(); ++b) to[b] = static_cast<S>(params_betas[b]);
    }
  }

  // Target edges scattered into the permuted right-hand side, then the two triangular solves.
  Row4<S>* x = scratch.x.data();
  std::fill(scratch.x.begin(), scratch.x.end(), Row4<S>{});
  AccumulateEdges(part_rot, features, &scratch, x);
  x[n_] = Row4<S>{};  // the pinned vertex stays at the origin; its row pads the dense supernodes
  Solve(x, scratch.soa.data());

  // Place: the root part's centroid goes to world_from_body · (template root centroid).
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (int s : root_slots_) {
    for (int c = 0; c < 3; ++c) centroid[c] += static_cast<double>(x[s][c]);
  }
  centroid /= static_cast<double>(root_slots_.size());
  const Eigen::Vector3d root_rest = skel.joint(0).rest_position;
  const Eigen::Vector3d shift =
      pose.world_rotations[0] * (root_centroid_ - root_rest) + root_rest + transl - centroid;
  out->vertices.resize(num_vertices_, 3);
  double* o = out->vertices.data();
  for (int v = 0; v < num_vertices_; ++v) {
    const Row4<S>& y = x[slot_[v]];
    o[3 * v] = static_cast<double>(y[0]) + shift[0];
    o[3 * v + 1] = static_cast<double>(y[1]) + shift[1];
    o[3 * v + 2] = static_cast<double>(y[2]) + shift[2];
  }
  const int num_joints = static_cast<int>(regressor_sums_.size());
  out->joints.resize(num_joints, 3);
  for (int j = 0; j < num_joints; ++j) {
    double acc[3] = {0, 0, 0};
    for (int i = regressor_offsets_[j]; i < regressor_offsets_[j + 1]; ++i) {
      const Row4<S>& y = x[regressor_slots_[i]];
      for (int c = 0; c < 3; ++c) acc[c] += regressor_weights_[i] * static_cast<double>(y[c]);
    }
    for (int c = 0; c < 3; ++c) out->joints(j, c) = acc[c] + regressor_sums_[j] * shift[c];
  }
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
  kernel_->Run(*model_, model_->skeleton.Pose(params), params.betas, params.part_betas,
               params.transl, out);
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
  kernel_->Run(*model_, pose, betas, Eigen::MatrixXd(), transl, out);
  return absl::OkStatus();
}

int64_t Synthesizer::FactorNonZeros() const { return kernel_->FactorNonZeros(); }

}  // namespace scape
