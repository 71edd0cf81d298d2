#pragma once

// SCAPE mesh synthesis (seed: scape-shape-and-pose-from-images §3, Eq. 4):
//   y = argmin_y Σ_k Σ_{j=2,3} ‖R_{p[k]} D_k(β) Q_k(R) x_{k,j} − (y_{k,j} − y_{k,1})‖²,
// a linear least-squares problem in the vertex positions whose normal matrix GᵀG depends only on
// the template's connectivity. It is factored once per model (sparse Cholesky with a fill-reducing
// ordering, one vertex pinned to remove the translation null space); each synthesis then costs the
// per-triangle transforms, one scatter and two triangular solves with three right-hand sides
// interleaved. The result is placed in the world by the root part's rigid transform: the centroid
// of the root part's vertices goes where world_from_body takes the template's. Each thread keeps
// the per-triangle shape terms D_k(β) of its last betas and pose terms Q_k x of its last joint
// rotations, and recomputes only those whose inputs changed (bit for bit the same result): a fit's
// local refinement moves one joint at a time, and tracking holds the betas.

#include <cstdint>
#include <memory>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/body/body_params.h"
#include "core/body/scape_model.h"

namespace scape {

// Arithmetic used by the per-triangle transforms and the triangular solves.
enum class SynthesisPrecision {
  kDouble,  // reproduces the template to ~1e-12 relative
  kFloat,   // ~1e-6 relative (sub-micrometre on a body): half the memory traffic
};

// Fill-reducing ordering of the normal matrix before factorization.
enum class FillOrdering { kAmd, kMetis };

struct SynthesizerOptions {
  SynthesisPrecision precision = SynthesisPrecision::kDouble;
  FillOrdering ordering = FillOrdering::kMetis;
  absl::Status Validate() const;
};

// One synthesized body in the world frame.
struct BodyMesh {
  Vertices vertices;                                                 // #V by 3, metres
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> joints;  // #J by 3, metres
};

// Holds a model's precomputed data and factorization; Synthesize is const and safe to call from
// many threads at once (each thread has its own scratch; no locks).
class Synthesizer {
 public:
  // Validates the options and the model, then factors the model's normal matrix.
  static absl::StatusOr<std::unique_ptr<Synthesizer>> Create(
      std::shared_ptr<const ScapeModel> model, const SynthesizerOptions& options = {});
  ~Synthesizer();
  Synthesizer(const Synthesizer&) = delete;
  Synthesizer& operator=(const Synthesizer&) = delete;

  // Synthesizes the body: vertices in the template's correspondence and regressed joints. Betas may
  // be shorter than the model's components (missing ones are 0); part_betas, when given, shape each
  // part's faces instead. InvalidArgument names a bad field.
  absl::Status Synthesize(const BodyParams& params, BodyMesh* out) const;

  // Synthesizes from part rotations given directly (world_from_part per part and parent_from_part
  // per joint, e.g. estimated from a registered scan by Procrustes alignment) instead of joint
  // angles; the pose features are those of the local rotations (R_j − I). The root part's rest
  // joint moves by `transl`. Joints are regressed from the mesh.
  absl::Status SynthesizeFromPose(const SkeletonPose& pose, const Eigen::VectorXd& betas,
                                  const Eigen::Vector3d& transl, BodyMesh* out) const;

  const ScapeModel& model() const { return *model_; }
  const SynthesizerOptions& options() const { return options_; }
  // Non-zeros of the Cholesky factor (off-diagonal), a measure of the solve's cost.
  int64_t FactorNonZeros() const;

  class Kernel;

 private:
  Synthesizer(std::shared_ptr<const ScapeModel> model, const SynthesizerOptions& options);

  std::shared_ptr<const ScapeModel> model_;
  SynthesizerOptions options_;
  std::unique_ptr<Kernel> kernel_;
};

}  // namespace scape
