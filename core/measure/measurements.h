#pragma once

// Anthropometric measurements of a body (seed: scape-shape-and-pose-from-images §6.3, Fig. 9):
// "once the shape parameters have been estimated ... place the mesh with the corresponding shape in
// an appropriate pose" — the T-pose — and measure height and arm span, leg length and girths "by
// measuring distances between relevant landmark positions on the template mesh, or mass by
// computing the mesh volume".
//
// Frame: the body frame (+Z up, the body faces +Y, +X is its right; core/body/human_skeleton.h).
// The landmarks come from the skeleton's joints, found by the human skeleton's names (pelvis,
// chest, l_/r_upper_arm, l_/r_forearm, l_/r_hand, l_/r_thigh); the girths cut the trunk, the faces
// whose part is the pelvis, the chest or a thigh. With the hip line z_h (mean height of the thigh
// joints), the shoulder line z_s (mean height of the upper-arm joints) and the torso length
// L = z_s − z_h:
//   height       top of the head to the soles: max z − min z of the vertices;
//   arm_span     fingertip to fingertip: the vertices' extent along the arm axis (the horizontal
//                direction from the left to the right hand joint); meaningful in the T-pose;
//   arm_length   shoulder joint to fingertip along the arm axis (the vertices' extent beyond each
//                upper-arm joint, outwards), the mean of both arms; meaningful in the T-pose;
//   shoulder_width  the spacing of the two upper-arm joints along the arm axis (a biacromial
//                breadth: so arm_span ≈ 2 · arm_length + shoulder_width);
//   leg_length   inside leg length (crotch height): from the soles (min z) up to the crotch, where
//                the vertical line through the midpoint of the hip joints leaves the body going
//                down (where the thighs part when they touch);
//   chest_girth  the largest convex-hull perimeter of the trunk's horizontal sections in the band
//                from z_h + 0.55·L up to z_h + 0.80·L or 0.075·L below the armpits, whichever is
//                lower (the fullest part of the chest, clear of the armpit folds); the armpits'
//                height is that of the lowest vertex above the band's start lying sideways beyond
//                1.1 × the shoulder joints' half-spacing (the arm's underside in the T-pose);
//   waist_girth  the smallest in the band z_h + [0.15, 0.55]·L (the natural waist);
//   hip_girth    the largest in the band z_h + [−0.15, 0.15]·L (around the buttocks and both
//                thighs);
//   volume       the enclosed volume of the closed mesh (mass ≈ 1010 kg/m³ · volume).
// A convex hull's perimeter is what a tape measure pulled tight around a section reads: it bridges
// concavities (the spine's groove, the gap between the thighs).

#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/body/body_params.h"
#include "core/body/skeleton.h"
#include "core/body/synthesizer.h"
#include "core/geometry/mesh.h"

namespace scape {

// Joint positions, one row per skeleton joint (#J by 3), metres.
using JointPositions = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

// The measurements of one body, metres and m³ (definitions in the file comment).
struct BodyMeasurements {
  double height = 0;
  double arm_span = 0;
  double leg_length = 0;
  double chest_girth = 0;
  double waist_girth = 0;
  double hip_girth = 0;
  double volume = 0;
  double arm_length = 0;
  double shoulder_width = 0;
};

// The measurements as (name, value) pairs in declaration order, named "height", "arm_span",
// "leg_length", "chest_girth", "waist_girth", "hip_girth", "volume", "arm_length",
// "shoulder_width" (for JSON and tables).
std::vector<std::pair<std::string, double>> MeasurementList(const BodyMeasurements& m);

struct MeasurementOptions {
  // Spacing of the horizontal cuts that search each girth's band, metres, (0, 0.1].
  double slice_step = 0.004;
  // Girth bands, as fractions of the torso length L above the hip line (lo < hi, within [−1, 2]).
  double hip_band_lo = -0.15, hip_band_hi = 0.15;
  double waist_band_lo = 0.15, waist_band_hi = 0.55;
  double chest_band_lo = 0.55, chest_band_hi = 0.80;
  // The chest band ends at least this fraction of L below the armpits, [0, 1].
  double armpit_margin = 0.075;
  absl::Status Validate() const;
};

// Indices of the joints the measurements are defined from.
struct MeasurementJoints {
  int pelvis = -1, chest = -1;
  int upper_arm[2] = {-1, -1};  // left, right
  int forearm[2] = {-1, -1};
  int hand[2] = {-1, -1};
  int thigh[2] = {-1, -1};
};

// Finds the joints by the human skeleton's names; InvalidArgument names the first one missing.
absl::StatusOr<MeasurementJoints> FindMeasurementJoints(const Skeleton& skeleton);

// Points (x, y) where the plane z = height cuts the edges of the faces with face_mask[k] (every
// face when face_mask is empty, else #F entries), one point per cut edge of each face.
std::vector<Eigen::Vector2d> HorizontalSection(const TriMesh& mesh,
                                               const std::vector<bool>& face_mask, double height);

// Perimeter of the convex hull of 2D points, in their units (0 for fewer than two distinct points;
// twice the distance for collinear points).
double ConvexHullPerimeter(const std::vector<Eigen::Vector2d>& points);

// ConvexHullPerimeter(HorizontalSection(...)): the girth a tape measure reads at that height.
double SectionGirth(const TriMesh& mesh, const std::vector<bool>& face_mask, double height);

// Height (z) of the highest point below `start` where the vertical line through `start` crosses
// the surface; NotFound when it crosses none below it.
absl::StatusOr<double> HighestCrossingBelow(const TriMesh& mesh, const Eigen::Vector3d& start);

// Measures a closed mesh (#V by 3 vertices, #F by 3 faces, metres, body frame, in the T-pose) with
// its face parts (#F skeleton joint indices) and its joint positions in the same pose (#J by 3).
// InvalidArgument names a bad size, a missing joint or an empty section.
absl::StatusOr<BodyMeasurements> MeasureMesh(const TriMesh& mesh, const std::vector<int>& face_part,
                                             const Skeleton& skeleton, const JointPositions& joints,
                                             const MeasurementOptions& options = {});

// The canonical measuring pose of a body with these shape coefficients: the model's rest pose
// (transl and global_orient 0, body_pose 0) turned into the T-pose of Fig. 9. Each elbow is
// straightened (the forearm in line with the upper arm; beyond the elbow's limits if need be, for a
// rest pose such as MakeHuman's has its elbows bent at the end of their range), then each
// shoulder's DOFs are set, within their limits, so that the shoulder → wrist direction points
// horizontally sideways (−X for the left arm, +X for the right). The directions are those of the
// joints regressed from the synthesized body, so they follow the shape; the angles are solved for
// rigid arms, then the shoulders' are corrected by what the synthesized body shows (a few
// syntheses). `betas` may be shorter than the model's components (the others are 0).
absl::StatusOr<BodyParams> CanonicalPose(const Synthesizer& synthesizer,
                                         const Eigen::VectorXd& betas);
// The same for a shape given as a body's betas and part_betas (its other fields are ignored).
absl::StatusOr<BodyParams> CanonicalPose(const Synthesizer& synthesizer, const BodyParams& shape);

// Measurements of the body synthesized with `betas` in CanonicalPose (vertices in the model's
// template correspondence, joints regressed). The model's up must be +Z.
absl::StatusOr<BodyMeasurements> MeasureBody(const Synthesizer& synthesizer,
                                             const Eigen::VectorXd& betas,
                                             const MeasurementOptions& options = {});
// The same for a shape given as a body's betas and part_betas (its other fields are ignored).
absl::StatusOr<BodyMeasurements> MeasureBody(const Synthesizer& synthesizer,
                                             const BodyParams& shape,
                                             const MeasurementOptions& options = {});

}  // namespace scape
