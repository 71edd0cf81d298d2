#pragma once

// The shape analysis of one database as `scape analyze` and `scape bench analyze` run it (seed:
// posture-invariant-shape-analysis §3.3, §4.2–§4.3): both spaces (core/analysis/shape_space.h),
// their quality, how posture-invariant each is, and the pictures. Writes to `out_dir`:
//   analysis.json      per space (posture_invariant: PCA on the local coordinates and scale;
//                      standard: PCA on the vertices after generalized Procrustes analysis) its
//                      variances, components_95 (the components that hold 95 % of the variance)
//                      and, for k = 1 … K, compactness, generalization and specificity with their
//                      standard errors; where subjects appear in several postures, each space's
//                      posture_spread_ratio (PostureSpreadRatio of the first 10 weights); each
//                      component's posture change (the largest joint angle between its ±3σ bodies,
//                      degrees); each mesh's scale (mean geodesic distance, metres)
//   compactness.png, generalization.png, specificity.png   the curves of both spaces (the last
//                      two relative to their value at k = 1: the spaces' distances differ in kind)
//   components_posture_invariant.png, components_standard.png   the mean and each of the first
//                      components at ±3 standard deviations (rows), reconstructed from the local
//                      coordinates on the template (§3.4) or read off the vertices
//   mds_elbow.png      the seed's Fig. 4: classical MDS of the local coordinates of the vertices
//                      around the right elbow over the database (left) beside the same vertices'
//                      aligned positions (right); the subject with the most postures in red

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/analysis/shape_analysis.h"
#include "core/databases/database.h"

namespace scape::tools {

struct AnalysisOptions {
  int components = 20;            // K, >= 1
  int specificity_samples = 200;  // >= 1
  int scale_sources = 16;         // >= 1
  int preview_components = 3;     // >= 0
  uint64_t seed = 1;
};

struct DatabaseAnalysis {
  LaplaceTopology topology;
  ShapeFeatures features;
  ShapeSpace local, standard;  // learned on every mesh, at most `components` axes
  ShapeSpaceQuality local_quality, standard_quality;
  std::vector<int> subject;  // per mesh, an index of its subject
  nlohmann::json report;     // what analysis.json holds
};

// Errors name the mesh and the problem (ComputeShapeFeatures), or the file that cannot be written.
absl::StatusOr<DatabaseAnalysis> AnalyzeDatabase(const Database& db, const std::string& name,
                                                 const AnalysisOptions& options,
                                                 const std::string& out_dir);

}  // namespace scape::tools
