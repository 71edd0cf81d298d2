#pragma once

// The SCAPE body model's data (seed: scape-shape-and-pose-from-images §3; Anguelov et al. 2005):
// instance triangle edges y_{k,j} = R_{p[k]} · D_k · Q_k · x_{k,j}, j = 2, 3, with
//   R_p  the rigid rotation of part p (forward kinematics of the joint angles),
//   Q_k  the pose-dependent deformation, linear in the relative rotations of the joints adjacent
//        to the part (the entries of R_j − I, as SMPL's pose blend shapes; the seed uses twists),
//   D_k  the shape deformation, stacked over triangles and approximated by PCA: U·β + μ.
// The data is loaded once and read-only; synthesis (core/body/synthesizer.h) is a function of it.

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "absl/status/status.h"
#include "core/body/skeleton.h"
#include "core/geometry/mesh.h"

namespace scape {

// Most joints one triangle's pose deformation may depend on.
inline constexpr int kMaxPoseJointsPerFace = 8;
// Pose features per pose joint: the 9 entries of R_j − I.
inline constexpr int kPoseFeaturesPerJoint = 9;

// The pose features of one joint: R_j − I row-major (9 values), R_j its parent_from_part rotation;
// all zero in the rest pose.
inline void PoseFeatures(const Eigen::Matrix3d& local_rotation, double* out) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[3 * r + c] = local_rotation(r, c) - (r == c ? 1.0 : 0.0);
}

// The controls' names, in the order the maps use (units: core/measure/shape_controls.h).
inline const std::vector<std::string>& ShapeControlNames() {
  static const std::vector<std::string> names = {"height",      "weight",         "arm_length",
                                                 "leg_length",  "shoulder_width", "chest_girth",
                                                 "waist_girth", "hip_girth"};
  return names;
}

// Intuitive shape controls (learned and applied by core/measure/shape_controls.h): maps from C
// named measurements θ, standardized as z = (θ − mean) / stddev, to shape coefficients (betas, in
// units of σ). Empty (no names) when the model has none.
struct ShapeControlMaps {
  std::vector<std::string> names;  // ShapeControlNames(), or empty
  Eigen::VectorXd mean, stddev;  // C, over the bodies the maps were learned from; stddev > 0
  Eigen::MatrixXd correlation;   // C by C, of those bodies' z
  // Part-restricted map (seed kinematic-consensus-correspondence Eq. 12): the betas of the faces
  // of part j are part_map[j] · [1; z_Γj], Γj = part_inputs[j] (increasing control indices).
  std::vector<std::vector<int>> part_inputs;  // #J
  std::vector<Eigen::MatrixXd> part_map;      // #J, each K by 1 + |part_inputs[j]|
  // Unrestricted map (Eq. 11): every part's betas are unrestricted_map · [1; z], K by 1 + C.
  Eigen::MatrixXd unrestricted_map;
  // Linear measurement model: θ ≈ measure_map · [1; betas], C by 1 + K (in θ's units).
  Eigen::MatrixXd measure_map;
  bool empty() const { return names.empty(); }
};

struct ScapeModel {
  // Template mesh in the canonical rest pose, body frame, metres (#V by 3, #F by 3). Must be
  // connected.
  TriMesh template_mesh;
  // #F rigid part of each triangle; parts share the skeleton's joint indices.
  std::vector<int> face_part;
  // Kinematic tree with rest joint positions in the template's frame.
  Skeleton skeleton;

  // Pose regressors. Face k depends on the joints pose_joints[pose_joint_offsets[k] ..
  // pose_joint_offsets[k+1]) (a subset of Skeleton::AdjacentJoints of its part) and has a 9 × n_k
  // row-major block W_k, n_k = NumPoseFeatures(k) = 1 + 9·(number of those joints), at
  // PoseCoeffOffset(k) in pose_coeffs:
  //   vec(Q_k) (row-major) = W_k · [1, vec(R_a − I), vec(R_b − I), …]
  // where R_j is joint j's parent_from_part rotation and vec is row-major (PoseFeatures). Linear
  // blend skinning is linear in these matrices, so Q_k can express skinning-like deformation
  // exactly; the identity pose has all features 0 and Q_k = W_k's first column. For a face on the
  // child side of a joint the parent turns by R_jᵀ in the face's frame, and vec(R_jᵀ − I) is a
  // permutation of vec(R_j − I): one feature set serves both sides.
  std::vector<int> pose_joint_offsets;  // #F + 1, non-decreasing, starting at 0
  std::vector<int> pose_joints;         // pose_joint_offsets.back() joint indices
  std::vector<double> pose_coeffs;      // NumPoseCoeffs() = Σ_k 9·n_k

  // Shape PCA: vec(D) (9 values per face, row-major, faces in order) = mean + basis · (stddev ∘ β).
  Eigen::VectorXd shape_mean;    // 9·#F
  Eigen::MatrixXd shape_basis;   // 9·#F by K, unit columns
  // K, positive: the subjects' spread along each column (learned components come in order of
  // the spread of the edges they make, so these need not decrease).
  Eigen::VectorXd shape_stddev;

  // Joint positions of a synthesized mesh: joints (#J by 3) = joint_regressor (#J by #V) ·
  // vertices. Each row's weights sum to 1 so that the regressor follows rigid motions.
  Eigen::SparseMatrix<double, Eigen::RowMajor> joint_regressor;

  // Intuitive shape controls; optional (empty).
  ShapeControlMaps controls;

  // Length unit of all positions (only "m" is accepted) and the body's up axis (unit vector).
  std::string units = "m";
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  // Free-form provenance: source, date, how it was learned.
  std::map<std::string, std::string> metadata;

  int NumVertices() const { return template_mesh.NumVertices(); }
  int NumFaces() const { return template_mesh.NumFaces(); }
  int NumBetas() const { return static_cast<int>(shape_stddev.size()); }
  int NumPoseJoints(int k) const { return pose_joint_offsets[k + 1] - pose_joint_offsets[k]; }
  // n_k, the columns of face k's W_k: 1 + 9·NumPoseJoints(k).
  int NumPoseFeatures(int k) const { return 1 + kPoseFeaturesPerJoint * NumPoseJoints(k); }
  // Offset of face k's W_k in pose_coeffs: 9·(k + 9·pose_joint_offsets[k]).
  size_t PoseCoeffOffset(int k) const {
    return 9 * (static_cast<size_t>(k) +
                kPoseFeaturesPerJoint * static_cast<size_t>(pose_joint_offsets[k]));
  }
  // Length of pose_coeffs the joint lists call for: 9·(#F + 9·pose_joints.size()).
  size_t NumPoseCoeffs() const {
    return 9 * (static_cast<size_t>(NumFaces()) + kPoseFeaturesPerJoint * pose_joints.size());
  }

  // Checks every field: consistent sizes, finite numbers, indices in range, a valid skeleton, a
  // connected template, pose joints adjacent to each face's part. The error names the first
  // problem.
  absl::Status Validate() const;
};

// Pose regressors that make every Q_k the identity (no pose-dependent deformation), with each face
// depending on the given number of its part's adjacent joints (0 leaves only the constant term).
void SetIdentityPoseRegressors(ScapeModel* model, int joints_per_face);

// The minimum-norm affine combination of `vertices` that reproduces `target` exactly when the
// vertices are not all coplanar with it (else the least-squares one): weights summing to 1.
Eigen::VectorXd AffineWeights(const Vertices& template_vertices, const std::vector<int>& vertices,
                              const Eigen::Vector3d& target);

// Joint regressor whose row j is AffineWeights over the vertices of the triangles where joint j's
// part meets its parent's (the root uses its part's vertices), reproducing the rest joints exactly.
absl::Status BuildJointRegressor(ScapeModel* model);

}  // namespace scape
