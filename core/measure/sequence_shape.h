#pragma once

// One posture-invariant shape of a fitted sequence (seed: posture-invariant-shape-analysis §3.2,
// §3.4, §4.4; measurements as scape-shape-and-pose-from-images §6.3). Each frame's fitted body is
// synthesized; the local coordinates and scales of the frames' meshes (core/analysis/
// local_coordinates.h) are averaged and the mean is reconstructed (core/analysis/reconstruct.h)
// from the sequence's own body (the last frame's shape coefficients) in its measuring T-pose
// (CanonicalPose; the rest pose for a skeleton without the human joints, which is then not
// measured), as the seed starts a dressed scan's estimate from the template fitted to it, and kept
// at the size it gives (not rescaled to the frames' mean geodesic distance, which is a posture's:
// a walk's is 2 % below the T-pose's on the default model). The
// spread over the frames comes from each frame's own coordinates reconstructed the same way: its
// measurements' standard deviation, and each frame's shape against the sequence's (mean vertex
// distance after a rigid alignment, mean and standard deviation over the frames). What varies
// over a sequence whose frames share one set of shape coefficients is what the model's
// pose-dependent deformations and the fitted posture leave in the local coordinates.

#include <vector>

#include "absl/status/statusor.h"
#include "core/analysis/reconstruct.h"
#include "core/body/body_params.h"
#include "core/body/synthesizer.h"
#include "core/measure/measurements.h"

namespace scape {

struct SequenceShapeOptions {
  // Frames used, evenly spread over the sequence when it has more, >= 1.
  int max_frames = 12;
  // Its scale is unused (the shapes are not rescaled).
  ReconstructOptions reconstruct = [] {
    ReconstructOptions o;
    o.lbfgs_iterations = 50;
    return o;
  }();
  absl::Status Validate() const;
};

struct SequenceShape {
  Vertices vertices;              // #V by 3, the model's correspondence, T-pose, metres
  JointPositions joints;          // #J by 3, regressed from `vertices`
  bool measured = false;          // the skeleton has the human joints: measurements are set
  BodyMeasurements measurements;  // of `vertices`
  BodyMeasurements spread;        // standard deviation over the frames' own shapes
  double variation_mm = 0;        // the frames' shapes against the sequence's: mean
  double variation_sd_mm = 0;     //   and standard deviation over the frames
  int frames = 0;                 // frames used
};

// InvalidArgument for no frames or bad options; the synthesis' and reconstruction's errors.
absl::StatusOr<SequenceShape> PostureInvariantSequenceShape(
    const Synthesizer& synthesizer, const std::vector<BodyParams>& frames,
    const SequenceShapeOptions& options = {});

}  // namespace scape
