// The seed's experiment §4.1 where the answer is known (posture-invariant-shape-analysis): subject
// X's body, seen in another posture, reconstructed in the posture of subject T, against X generated
// directly in T's posture by MakeHuman.

#include <filesystem>
#include <map>
#include <random>

#include <gtest/gtest.h>

#include "core/analysis/geodesic.h"
#include "core/analysis/local_coordinates.h"
#include "core/analysis/reconstruct.h"
#include "core/analysis/shape_analysis.h"
#include "core/body/human_skeleton.h"
#include "core/databases/makehuman.h"
#include "core/geometry/mesh_ops.h"
#include "tests/testing/test_util.h"

namespace scape {
namespace {

std::string DataDir() { return testing::SharedDir() + "/makehuman"; }

// Per-vertex distances (metres) of `a` to `b` after the best rigid motion of `a` onto `b`.
Eigen::VectorXd AlignedDistances(const Vertices& a, const Vertices& b) {
  return (AlignedOnto(a, b) - b).rowwise().norm();
}

TEST(PostureInvariantReconstructionTest, MakeHumanSubjectXInThePostureOfT) {
  if (!std::filesystem::exists(DataDir() + "/3dobjs/base.obj"))
    GTEST_SKIP() << "MakeHuman data not found at " << DataDir();
  auto gen = MakeHumanGenerator::Load(DataDir());
  ASSERT_TRUE(gen.ok()) << gen.status();
  const Database& t = gen->Template();
  const Faces& faces = t.template_mesh.faces;
  std::mt19937_64 rng(26);
  const MakeHumanSubject subject_x = gen->SampleSubject(rng);
  const MakeHumanSubject subject_t = gen->SampleSubject(rng);
  auto x_rest = gen->MakeBody(subject_x);
  auto t_rest = gen->MakeBody(subject_t);
  ASSERT_TRUE(x_rest.ok() && t_rest.ok());
  // X in another posture: a sampled pose of our skeleton (arms, legs, torso moved).
  const MakeHumanPose pose = gen->SamplePose(rng);
  auto x_posed = gen->PoseBody(*x_rest, pose);
  ASSERT_TRUE(x_posed.ok()) << x_posed.status();

  auto topology = LaplaceTopology::Create(faces, t.template_mesh.NumVertices());
  ASSERT_TRUE(topology.ok()) << topology.status();
  auto omega = LocalCoordinates(*topology, *x_posed);
  ASSERT_TRUE(omega.ok()) << omega.status();
  auto scale = MeanGeodesicDistance({*x_posed, faces}, 16);
  ASSERT_TRUE(scale.ok()) << scale.status();
  ReconstructOptions o;
  o.lbfgs_iterations = 50;
  o.scale = scale->mean;
  o.scale_sources = 16;
  auto r = Reconstruct(*topology, *omega, t_rest->vertices, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_LT(r->energy, r->fixed_point_energy);

  // Per part (the one most of a vertex's faces belong to): its vertices.
  const std::vector<int> vertex_part =
      VertexParts(faces, t.face_part, t.template_mesh.NumVertices());
  std::map<int, std::vector<int>> parts;
  for (size_t v = 0; v < vertex_part.size(); ++v)
    parts[vertex_part[v]].push_back(static_cast<int>(v));
  const auto rows = [](const Vertices& x, const std::vector<int>& m) {
    Vertices out(m.size(), 3);
    for (size_t k = 0; k < m.size(); ++k) out.row(k) = x.row(m[k]);
    return out;
  };
  // Over the body: the reconstruction is X in T's posture, far closer to X at rest than X in its
  // own posture is.
  const double body = AlignedDistances(r->vertices, x_rest->vertices).mean();
  const double posture = AlignedDistances(*x_posed, x_rest->vertices).mean();
  EXPECT_LT(body, 0.03) << "mean error over the body " << body * 1000 << " mm";
  EXPECT_LT(body, 0.25 * posture) << "X in its own posture: " << posture * 1000 << " mm";
  // Part by part (each aligned on its own, so a limb held at another angle does not count): X's
  // shape, within about a centimetre, and closer to it than T's own body.
  double sum = 0, sum_t = 0;
  for (const auto& [p, m] : parts) {
    const double e = AlignedDistances(rows(r->vertices, m), rows(x_rest->vertices, m)).mean();
    sum += e;
    sum_t += AlignedDistances(rows(t_rest->vertices, m), rows(x_rest->vertices, m)).mean();
    EXPECT_LT(e, 0.025) << "part " << p << ": " << e * 1000 << " mm";
  }
  const double per_part = sum / parts.size(), per_part_t = sum_t / parts.size();
  EXPECT_LT(per_part, 0.012) << "mean over the parts " << per_part * 1000 << " mm";
  EXPECT_LT(per_part, per_part_t) << "subject T: " << per_part_t * 1000 << " mm";
}

}  // namespace
}  // namespace scape
