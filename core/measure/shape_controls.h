#pragma once

// Intuitive shape controls (seed: kinematic-consensus-correspondence §4, Eq. 11–12): a body made
// from measurements a person can state (height 1.85 m, weight 80 kg, …) instead of PCA
// coefficients, and the measurements a fit must keep.
//
// Controls θ (C = 8, in this order): height (m), weight (kg, 1010 kg/m³ · volume), arm_length,
// leg_length, shoulder_width, chest_girth, waist_girth, hip_girth (m), as core/measure/
// measurements.h defines them on the canonical T-pose; standardized as z = (θ − mean) / stddev.
//
// Learning. The training bodies are the model's own shape space sampled, β ~ N(0, I) clipped to
// ±clip (the learned PCA is the model of the subjects it was learned from; samples give as many
// bodies as the regression needs), each measured. The seed's per-triangle least squares
// (Eq. 12) S_k ≈ Ψ_k · [1; z_Γk], with Γ_k the controls of triangle k's part, has a closed form
// here: every training S^i = μ + U·diag σ·β^i is linear in β^i, so
//   Ψ_k = [μ_k, 0] + U_k·diag σ·A_Γ,   A_Γ = argmin_A Σ_i ‖β^i − A·[1; z^i_Γ]‖²  (K by 1 + |Γ|),
// the same A for every triangle of a part: the map gives each part its own betas
// β_p = A_Γp·[1; z_Γp] (BodyParams::part_betas). Γ by part, so that a control moves only the
// parts it concerns (the leg length neither the head, the chest nor the arms):
//   head                      height, weight
//   chest                     height, weight, shoulder_width, chest_girth, waist_girth
//   pelvis                    height, weight, leg_length, waist_girth, hip_girth
//   upper arm, forearm, hand  height, weight, arm_length
//   thigh                     height, weight, leg_length, hip_girth
//   shin, foot                height, weight, leg_length
// Eq. 11's unrestricted map, β = Ψ·[1; z] for every part, is learned beside it for comparison.
// A linear measurement model θ ≈ M·[1; β] (the same samples) turns known measurements into an
// affine subspace of betas for a fit (KnownMeasurementConstraint).
//
// Applying. Controls not given take their most likely values given the others (the training
// bodies' z are near-Gaussian: z_u = R_ug·R_gg⁻¹·z_g, R the correlation). A map predicts a body
// whose measurements are close to the request but not equal (the regression's residual), so the
// inputs are corrected by what the synthesized body measures, z_in ← z_in + (z_req − z_meas) on
// the given controls, until every given one is within tolerance (or the iterations run out; the
// best body is kept): the map keeps each control to its parts, the correction makes it exact.

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/body/body_params.h"
#include "core/body/scape_model.h"
#include "core/body/synthesizer.h"
#include "core/measure/measurements.h"

namespace scape {

// A body's mass per volume, kg/m³ (weight = density · volume).
inline constexpr double kBodyDensity = 1010.0;

struct ShapeControlSpec {
  const char* name;
  const char* unit;  // "m" or "kg"
};
// The C controls in order (the file comment's list).
const std::vector<ShapeControlSpec>& ShapeControlSpecs();

// The controls' values of measured body (C values, the specs' units).
Eigen::VectorXd ControlValues(const BodyMeasurements& m);

// Γ: the controls (indices into ShapeControlSpecs) that shape each part of a human skeleton
// (core/body/human_skeleton.h names); InvalidArgument names a part it does not know.
absl::StatusOr<std::vector<std::vector<int>>> PartControlInputs(const Skeleton& skeleton);

struct ShapeControlOptions {
  int samples = 240;    // training bodies, >= 4·C
  double clip = 2.5;    // the sampled betas' bound, in σ, (0, 4]
  uint64_t seed = 1;    // of the samples
  double ridge = 1e-6;  // Tikhonov weight on the maps' slopes (z is unit-variance), >= 0
  int threads = 2;      // >= 1
  absl::Status Validate() const;
};

// Learns the maps for the synthesizer's model (which must have the human skeleton and +Z up).
absl::StatusOr<ShapeControlMaps> LearnShapeControls(const Synthesizer& synthesizer,
                                                    const ShapeControlOptions& options = {});
// The same for a model, through a synthesizer made for it (the model's own controls ignored).
absl::StatusOr<ShapeControlMaps> LearnShapeControls(const ScapeModel& model,
                                                    const ShapeControlOptions& options = {});

enum class ControlMapKind {
  kPartRestricted,  // Eq. 12: each part driven by its own controls (part_betas)
  kUnrestricted,    // Eq. 11: one set of betas from every control
};

// The body shape a map gives for standardized controls z (C values): part_betas for the
// part-restricted map, betas for the unrestricted one.
BodyParams MapControls(const ShapeControlMaps& maps, const Eigen::VectorXd& z, ControlMapKind kind);

// Parses "name=value,name=value" (the specs' names and units) into a request; InvalidArgument
// names a malformed or unknown entry.
absl::StatusOr<std::map<std::string, double>> ParseControlValues(const std::string& text);

struct ControlRequest {
  std::map<std::string, double> values;  // given controls by name, the specs' units
  ControlMapKind kind = ControlMapKind::kPartRestricted;
  int max_iterations = 8;          // syntheses, >= 1 (1: the map alone, no correction)
  double length_tolerance = 2e-4;  // m, of lengths and girths, > 0
  double weight_tolerance = 0.05;  // kg, > 0
};

struct ControlledBody {
  BodyParams shape;           // betas or part_betas (body_pose empty)
  Eigen::VectorXd requested;  // C: the given values, the others completed
  std::vector<bool> given;    // C
  Eigen::VectorXd measured;   // C: the body's controls
  BodyMeasurements measurements;
  int iterations = 0;  // syntheses used
};

// The body with the requested measurements. InvalidArgument names an unknown control, a value
// that is not finite or one more than 4 standard deviations from the learned bodies' (what the
// model can make); FailedPrecondition when the model has no controls.
absl::StatusOr<ControlledBody> ShapeFromControls(const Synthesizer& synthesizer,
                                                 const ControlRequest& request);

// Known measurements (by control name) as the affine subspace of the first `num_betas` betas
// whose linear measurement model gives them (the other betas 0): the least-squares solution when
// they cannot all be met. InvalidArgument names an unknown control or a bad value.
absl::StatusOr<ShapeConstraint> KnownMeasurementConstraint(
    const ShapeControlMaps& maps, const std::map<std::string, double>& known, int num_betas);

// Mean displacement (metres) of the vertices of the faces of `part` between two bodies in the
// template's correspondence, after aligning that part of `b` rigidly onto `a`'s: how much the
// part's shape, not its place, differs.
double PartShapeChange(const TriMesh& a, const Vertices& b, const std::vector<int>& face_part,
                       int part);

}  // namespace scape
