#pragma once

#include <cstdint>

#include "absl/status/statusor.h"
#include "core/body/scape_model.h"

namespace scape {

// A SCAPE model on a closed tube: a chain of rigid parts along +Z with pose deformations that blend
// and bulge the triangles near each joint and smooth random shape components. It exercises every
// part of the model and of synthesis at any mesh size, with known structure, for tests and
// benchmarks that must not depend on a learned body.
struct TubeModelOptions {
  int rings = 125;     // rings of vertices along the tube, >= 3
  int segments = 100;  // vertices per ring, >= 3; #V = rings·segments + 2, #F = 2·segments·rings
  int parts = 5;       // rigid parts along the chain, >= 1 (joint j at height length·j/parts)
  double length = 1.0;           // metres
  double radius = 0.1;           // metres
  int betas = 10;                // shape components
  int joints_per_face = 2;       // nearest adjacent joints each triangle's Q depends on, 0..2
  double pose_amplitude = 0.05;  // size of the bulge per radian of twist, at a joint
  uint64_t seed = 1;
  absl::Status Validate() const;
};

absl::StatusOr<ScapeModel> MakeTubeModel(const TubeModelOptions& options);

}  // namespace scape
