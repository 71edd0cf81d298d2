#pragma once

// A small learned procedural body model for tests that need a real body (a human skeleton, a
// learned shape space): the procedural database at about 3,000 vertices, learned with a given
// number of shape components.

#include <memory>

#include "absl/status/statusor.h"
#include "core/databases/procedural_body.h"
#include "core/learn/scape_learner.h"

namespace scape::testing {

// The model of `pose_count` poses and `shape_subjects` subjects, `components` shape components.
inline absl::StatusOr<ScapeModel> SmallProceduralModel(int pose_count, int shape_subjects,
                                                       int components) {
  ProceduralBodyOptions po;
  po.target_vertices = 3000;
  po.cell_size = 0.012;
  po.pose_count = pose_count;
  po.shape_subjects = shape_subjects;
  absl::StatusOr<Database> db = MakeProceduralDatabase(po);
  if (!db.ok()) return db.status();
  LearnOptions lo;
  lo.components = components;
  return LearnScapeModel(*db, lo);
}

}  // namespace scape::testing
