#pragma once

// Learning a SCAPE model from a body database (seed: scape-shape-and-pose-from-images §3, after
// Anguelov et al. 2005; the model is y_{k,j} = R_{p[k]} D_k Q_k x_{k,j}, Eq. 1). LearnScapeModel
// runs these stages:
//   1. rigid part rotations R_p of every pose-set mesh (§3, "Rigid deformations"), from its
//      ground-truth pose when the database has one, else by closed-form (Kabsch) alignment of each
//      part's vertices to the template's;
//   2. per pose-set mesh, the pose deformations Q_k of every triangle (§3, "Non-rigid
//      pose-dependent deformations", Eq. 2):
//        min Σ_k Σ_j ‖R_{p[k]} Q_k x_{k,j} − y_{k,j}‖² + ρ_Q Σ_{k~k', same part} ‖Q_k − Q_k'‖²
//      (plus a small pull towards I for the direction no edge constrains): one sparse system
//      per row of Q, the same matrix for every pose and row, factored once;
//   3. per triangle, the linear map from pose to Q (§3, same paragraph): ridge regression of
//      vec(Q_k) on [1, vec(R_j − I) of its nearest adjacent joints j] (R_j the joint's
//      parent_from_part rotation). The seed regresses on the joints' twists (axis-angle); the
//      rotation matrices are used instead, as SMPL's pose blend shapes do (Loper et al. 2015),
//      because skinning, which the databases' poses largely are, is linear in them (chosen with
//      scape bench learn);
//   4. per shape-set mesh (standard pose), the shape deformations D_k (§3, "Non-rigid body
//      shape-dependent deformations", Eq. 3) with the smoothness term ρ_D Σ_{k~k'} ‖D_k − D_k'‖²
//      between all adjacent triangles;
//   5. PCA of the stacked D over subjects (§3, "Learning the SCAPE model"; Gram-matrix
//      eigendecomposition), components chosen by explained variance or given; the joint regressor
//      from the template. The PCA's norm is that of the edges D makes, Σ_k ‖D_k Q_k x_k‖² over
//      each triangle's standard-pose edges, not the plain ‖D‖²: each triangle then counts by its
//      size, and D's action on the normal, which moves no vertex, not at all (chosen with scape
//      bench learn).
// Held-out meshes of both sets measure the model (vertex errors in mm) against a rigid-parts
// baseline (Q = I) and, when the database has skin weights, linear blend skinning.

#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/body/scape_model.h"
#include "core/databases/database.h"

namespace scape {

// Options of LearnScapeModel; Validate() names the first bad field.
struct LearnOptions {
  // Shape components: 0 chooses the fewest that explain `explained_variance` of the training
  // subjects' shape variance, at most max_components.
  int components = 0;
  double explained_variance = 0.99;
  int max_components = 64;
  // Each triangle's Q depends on its part's nearest adjacent joints, at most this many (1..8).
  int joints_per_face = 2;
  // Smoothness weights ρ_Q, ρ_D relative to the mean squared template edge length, and the pull
  // towards the identity for unconstrained directions.
  double pose_smoothness = 0.05;
  double shape_smoothness = 0.05;
  double identity_pull = 1e-3;
  // Ridge weight on the slopes (the R − I coefficients) of the pose regressors, relative to the
  // number of poses.
  double pose_ridge = 1e-3;
  // Every holdout_every-th mesh of each set (offset 1) is held out for evaluation; 0 holds out
  // none.
  int holdout_every = 8;
  // Use the database's ground-truth joint angles for R_p of the meshes that have them.
  bool use_ground_truth_pose = true;
  absl::Status Validate() const;
};

// What learning measured; vertex errors are means over vertices and held-out meshes, in mm, after
// removing the best translation.
struct LearnReport {
  int pose_meshes_train = 0, pose_meshes_heldout = 0;
  int shape_meshes_train = 0, shape_meshes_heldout = 0;
  int components = 0;
  double explained_variance = 0;              // of the chosen components, training subjects
  double heldout_pose_vertex_error_mm = 0;    // SCAPE pose deformation, held-out poses
  double baseline_pose_vertex_error_mm = 0;   // rigid parts (Q = I), same poses
  double skinning_pose_vertex_error_mm = -1;  // linear blend skinning, when weights exist; else −1
  double max_pose_vertex_error_mm = 0;        // worst vertex over held-out poses (SCAPE)
  // Each held-out pose: its name and mean vertex errors of SCAPE, rigid parts and skinning (−1 when
  // there are no weights), mm.
  struct PoseError {
    std::string pose;
    double scape_mm = 0, rigid_mm = 0, skinning_mm = -1;
  };
  std::vector<PoseError> heldout_pose_errors;
  double heldout_shape_vertex_error_mm = 0;   // held-out subjects with the chosen components
  std::vector<double> shape_error_by_components_mm;  // k = 1 .. max_components (as available)
  // Root mean square of the held-out subjects' coefficients, per component in units of its
  // stddev (about 1 where the training subjects represent the population).
  std::vector<double> heldout_shape_coefficient_rms;
  std::string rotation_source;                       // "ground truth" or "procrustes"
  double seconds = 0;                                // total learning time
  std::vector<std::pair<std::string, double>> step_seconds;  // per step
};

// Called with a step's name and its fraction done in [0, 1], for progress displays.
using LearnProgress = std::function<void(const std::string& step, double fraction)>;

// Learns a model from `db` (stages 1–5 above), holding out meshes for `report` when given;
// `progress` (optional) hears of the long stages. InvalidArgument names a bad option or a database
// with too few meshes to learn from.
absl::StatusOr<ScapeModel> LearnScapeModel(const Database& db, const LearnOptions& options,
                                           LearnReport* report = nullptr,
                                           const LearnProgress& progress = nullptr);

// Rigid rotation (world_from_template) of each part, by Kabsch alignment of the part's vertices
// (those of its faces) in `vertices` to the template's; #J rotations.
std::vector<Eigen::Matrix3d> PartRotations(const Database& db, const Vertices& vertices);

}  // namespace scape
