#pragma once
// Correspondence between two scan databases with a kinematic consensus (seed:
// kinematic-consensus-correspondence §3.2, Eq. 6–7). Each database's scans are in inner
// correspondence (one topology per database, scans of several subjects and postures). The result
// is one correspondent on the target topology for every source vertex, the same in every target
// posture:
//   1. κ(t): each target scan's most similar source scan, the nearest centred marker vector (the
//      markers' coordinates stacked in marker order; the distance in their full PCA space);
//   2. the rough pairwise registrations S_κ(t) → T_t (Eq. 1, nonrigid_registration.h) and their
//      correspondences c_i^t (the target point nearest each registered vertex);
//   3. ω_i^t (Eq. 7): ω = exp(−ē²/2σ²), ē the mean over the other targets u of the distance between
//      c_i^t carried to T_u (the target topology is shared) and pair u's registered vertex i, σ the
//      targets' resolution; normalized per vertex so that its best pair has ω = 1. This is a proxy
//      for the seed's ē: the seed learns a SCAPE model from C_κ(t),t, poses it as T_u and measures
//      it against T_u; here pair t's correspondence is judged by how far it disagrees with the
//      other pairs' registrations, which needs no model;
//   4. the joint fit (Eq. 6): every used pair deformed again through the seed's schedule, all with
//      one shared correspondence c_i, found as the closest point on the targets' super surface
//      (the targets stacked into one 3·P-dimensional mesh: a super vertex per target vertex) to
//      the super vertex of the pairs' deformed vertex i, weighted by ω_i^t (the candidates are the
//      `neighbours` nearest unweighted super vertices' faces); ED weighted by ω_i^t and 0 beyond
//      each pair's outlier threshold. Unlike Eq. 6, ES and EM are not weighted by ω, and the joint
//      fit checks no normals and no rims (the pairwise stage does).
// `portion` keeps the best pairs (by κ distance) in the joint fit (the seed's Fig. 7); the
// correspondence then holds for every target.
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/register/nonrigid_registration.h"

namespace scape {

// Scans in inner correspondence: one topology, many vertex sets (metres, one frame).
struct ScanSet {
  Faces faces;
  std::vector<Vertices> scans;
};

// A point of a topology: a face and barycentric coordinates of its corners, per source vertex.
struct SurfacePoints {
  std::vector<int> face;  // #V_source
  Vertices barycentric;   // #V_source by 3
  // The points on one scan of the topology (#V_source by 3).
  Vertices On(const Vertices& scan, const Faces& faces) const;
};

struct ConsensusOptions {
  NonrigidOptions registration;  // the pairwise registrations and the joint fit's schedule
  double portion = 1.0;          // best fraction of pairs in the joint fit, (0, 1]
  double sigma_m = 0;            // Eq. 7's σ, metres; 0: the targets' mean edge length
  int neighbours = 8;            // target vertices searched per super-vertex query, [1, 32]
  // Hears of the two long steps ("pairwise registrations", "joint fit") and the fraction of each
  // done, in [0, 1], from the calling thread (may be empty).
  std::function<void(const std::string& step, double fraction)> progress;
  absl::Status Validate() const;
};

struct ConsensusResult {
  std::vector<int> kappa;                // per target, its source scan
  std::vector<double> kappa_distance_m;  // per target, the marker-vector distance to it
  std::vector<SurfacePoints> pairwise;   // per target, pair κ(t)→t's correspondence
  std::vector<int> used;                 // the targets whose pairs took part in the joint fit
  Eigen::MatrixXd omega;                 // #V_source by #targets (0 for pairs not used)
  SurfacePoints consensus;               // the shared correspondence
  std::vector<Vertices> deformed;        // per used target, its pair's deformed source
  double pairwise_seconds = 0, joint_seconds = 0;
};

// Errors: bad options; databases without scans, of mismatched sizes or with non-finite
// coordinates; markers out of range or of the wrong count (`target_markers[t]` is L by 3 for the
// L `marker_vertices` of the source topology).
absl::StatusOr<ConsensusResult> RegisterWithConsensus(const ScanSet& sources,
                                                      const ScanSet& targets,
                                                      const std::vector<int>& marker_vertices,
                                                      const std::vector<Vertices>& target_markers,
                                                      const ConsensusOptions& options);

}  // namespace scape
