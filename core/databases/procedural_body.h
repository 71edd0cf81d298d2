#pragma once

// The procedural human body: the embedded default database, made without outside data.
//
// The template is the zero set of blended implicit primitives (ellipsoids and tapered capsules for
// the torso, neck, head, arms with hands and thumbs, legs with feet) laid along the project's human
// skeleton (core/body/human_skeleton.h) in its T-pose, polygonized once by marching tetrahedra and
// remeshed isotropically to about 12,500 vertices (the size of the SCAPE template). Every subject
// and every pose is a smooth deformation of that one template, so all meshes share its
// connectivity:
//   subject:  per-part affine maps (stature and limb, torso lengths; shoulder and hip widths;
//             chest, waist and hip girths; mass; sex-typical proportions) blended with the skin
//             weights, plus breast and belly displacement fields;
//   pose:     pose-dependent displacements in the rest pose (biceps and deltoid bulging with
//             flexion and raising, calf and hamstring flesh pushed out at a bent knee, volume kept
//             at bent joints), then linear blend skinning with the skeleton's forward kinematics.
// The pose displacements are non-linear in the joint angles, so SCAPE's pose regressors have
// something real (and not exactly linear) to learn (seed: scape-shape-and-pose-from-images §3).

#include <cstdint>
#include <random>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/body/body_params.h"
#include "core/databases/database.h"

namespace scape {

// Anthropometric factors of one subject, each relative to the template (1 = template). Lengths and
// widths scale the corresponding segments; girths scale cross-sections.
struct BodyShapeFactors {
  double stature = 1.0;         // overall size (template 1.75 m)
  double mass = 1.0;            // overall girth of torso and limbs (heavier > 1)
  double shoulder_width = 1.0;  // shoulder-joint spacing and upper-chest width
  double hip_width = 1.0;       // hip-joint spacing and pelvis width
  double arm_length = 1.0;      // upper arm + forearm + hand, relative to stature
  double leg_length = 1.0;      // floor to hip, relative to stature
  double torso_length = 1.0;    // hip to shoulder, relative to stature
  double chest_girth = 1.0;
  double waist_girth = 1.0;
  double hip_girth = 1.0;
  double muscle = 1.0;  // limb girth beyond mass
  double female = 0.0;  // 0 = male-typical, 1 = female-typical proportions and breasts
};

struct ProceduralBodyOptions {
  int pose_count = 80;          // poses in the pose set (the template subject), >= 1
  int shape_subjects = 120;     // subjects in the shape set (standard pose), >= 1
  int target_vertices = 12500;  // template size, 2,000 .. 200,000
  double cell_size = 0.008;     // marching-tetrahedra grid step, metres, (0, 0.05]
  uint64_t seed = 1;
  absl::Status Validate() const;
};

// One generated subject in the standard pose, with its own skeleton.
struct ProceduralSubject {
  BodyShapeFactors factors;
  Vertices rest;              // #V by 3, metres, body frame, in the template's correspondence
  std::vector<Joint> joints;  // the template's skeleton with this subject's joint positions
};

class ProceduralBodyGenerator {
 public:
  // Builds the template (polygonize, remesh, parts, skin weights): a few seconds.
  static absl::StatusOr<ProceduralBodyGenerator> Create(const ProceduralBodyOptions& options = {});

  // Template mesh, face parts, skeleton (HumanJoints(1.75) with its DOFs and limits), skin weights.
  const Database& Template() const { return template_; }
  const ProceduralBodyOptions& options() const { return options_; }

  // A subject sampled from a plausible adult population (both sexes, stature ±3σ).
  BodyShapeFactors SampleFactors(std::mt19937_64& rng) const;
  ProceduralSubject MakeSubject(const BodyShapeFactors& factors) const;

  // The subject in a pose: pose displacements, then skinning by forward kinematics of `params`
  // (body_pose in the skeleton's DOFs; global_orient about the root joint; transl). Vertices #V
  // by 3.
  Vertices Pose(const ProceduralSubject& subject, const BodyParams& params) const;

  // Pose `index` of the deterministic pose list: arm raises, elbow and knee bends, twists, walking
  // phases, crouches, then random poses within the joint limits (from `rng`). body_pose only.
  BodyParams SamplePose(int index, std::mt19937_64& rng) const;

 private:
  ProceduralBodyGenerator() = default;

  ProceduralBodyOptions options_;
  Database template_;
  Vertices normals_;  // #V by 3 template vertex normals
  // Per-vertex skin weights, dense #V by #J (15 parts), rows summing to 1.
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> weights_;
  // Pose displacement fields: per joint DOF that drives one, a per-vertex amplitude profile.
  struct PoseField {
    int dof = 0;              // body_pose index
    double sign = 1.0;        // the flexing direction of the DOF
    double amplitude = 0;     // metres per unit of the response
    int power = 1;            // response = (sign·θ / (π/2))^power for sign·θ > 0, else 0
    Eigen::VectorXd profile;  // #V weights in [0, 1]; displacement along the template normal
  };
  std::vector<PoseField> pose_fields_;
  Eigen::VectorXd breast_profile_, belly_profile_;  // #V, forward displacement fields
};

// The procedural database: a pose set (the template subject in options.pose_count poses, with the
// ground-truth parameters) and a shape set (options.shape_subjects sampled subjects in the
// standard pose, with their height, volume and mass as measurements). Deterministic for a seed.
absl::StatusOr<Database> MakeProceduralDatabase(const ProceduralBodyOptions& options = {});

}  // namespace scape
