#include "core/register/hole_filling.h"

#include <memory>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/register/scan_registration.h"
#include "core/register/surface_index.h"
#include "tests/testing/small_model.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

// A body of a small learned procedural model in the rest pose, its own mesh cut open on the belly,
// one thigh and the top of the head: the template registered onto it covers the holes with the
// template's shape; the model's patches, from the shape the seen triangles say, come nearer the
// truth, and the coefficients found are the body's.
TEST(FillHoles, TheModelsPatchesBeatTheTemplatesFill) {
  auto learned = testing::SmallProceduralModel(12, 30, 6);
  ASSERT_TRUE(learned.ok()) << learned.status();
  const auto model = std::make_shared<const ScapeModel>(std::move(*learned));
  const auto synth = Synthesizer::Create(model).value();

  BodyParams truth_params;
  truth_params.body_pose = Eigen::VectorXd::Zero(model->skeleton.NumPoseDofs());
  truth_params.betas = Eigen::VectorXd::Zero(6);
  truth_params.betas.head(3) << 1.5, -1.0, 0.8;
  BodyMesh truth;
  ASSERT_TRUE(synth->Synthesize(truth_params, &truth).ok());
  const Faces& faces = model->template_mesh.faces;
  const double top = truth.vertices.col(2).maxCoeff();
  const Eigen::Vector3d belly = truth.joints.row(0).transpose() + Eigen::Vector3d(0, 0.12, 0.15);
  const Eigen::Vector3d thigh = truth.joints.row(model->skeleton.FindJoint("l_shin")).transpose() +
                                Eigen::Vector3d(0, 0, 0.2);
  const auto in_hole = [&](const Eigen::Vector3d& p) {
    return p.z() > top - 0.04 || (p - belly).norm() < 0.09 || (p - thigh).norm() < 0.07;
  };
  std::vector<int> kept;
  for (int f = 0; f < faces.rows(); ++f) {
    const Eigen::Vector3d c = (truth.vertices.row(faces(f, 0)) + truth.vertices.row(faces(f, 1)) +
                               truth.vertices.row(faces(f, 2)))
                                  .transpose() /
                              3;
    if (!in_hole(c)) kept.push_back(f);
  }
  ASSERT_LT(kept.size(), faces.rows() * 0.97);
  Faces holey(kept.size(), 3);
  for (size_t f = 0; f < kept.size(); ++f) holey.row(f) = faces.row(kept[f]);
  const auto index = SurfaceIndex::Build(TargetSurface{truth.vertices, {}, holey}, "scan");
  ASSERT_TRUE(index.ok()) << index.status();
  std::vector<RegistrationMarker> markers;
  for (int v : SpreadVertices(model->template_mesh.vertices, 48))
    if (!in_hole(truth.vertices.row(v).transpose()))
      markers.push_back({v, truth.vertices.row(v).transpose()});
  NonrigidOptions ro;
  ro.threads = 2;
  const auto reg = RegisterNonrigid(model->template_mesh, *index, markers, ro);
  ASSERT_TRUE(reg.ok()) << reg.status();

  const auto fill = FillHoles(*synth, *reg);
  ASSERT_TRUE(fill.ok()) << fill.status();
  EXPECT_GT(fill->filled_vertices, 0);
  EXPECT_LT((fill->betas.head(3) - truth_params.betas.head(3)).norm(), 0.35) << fill->betas;
  double e_model = 0, e_template = 0, e_seen = 0;
  int holes = 0, seen = 0;
  for (int v = 0; v < model->NumVertices(); ++v) {
    const double em = (fill->filled.row(v) - truth.vertices.row(v)).norm();
    if (in_hole(truth.vertices.row(v).transpose())) {
      e_model += em;
      e_template += (reg->vertices.row(v) - truth.vertices.row(v)).norm();
      ++holes;
    } else if (fill->observed[v]) {
      e_seen += em;
      ++seen;
      // Seen vertices keep the registration (to the round trip through the model's frame).
      EXPECT_LT((fill->filled.row(v) - reg->vertices.row(v)).norm(), 1e-9);
    }
  }
  ASSERT_GT(holes, 50);
  e_model /= holes;
  e_template /= holes;
  EXPECT_LT(e_model, 0.5 * e_template) << e_model << " against " << e_template;
  EXPECT_LT(e_model, 0.003);
  EXPECT_LT(e_seen / seen, 0.005);

  // A registration of another model's size, and one that saw nothing, are named.
  NonrigidResult wrong = *reg;
  wrong.vertices.conservativeResize(10, 3);
  EXPECT_THAT(std::string(FillHoles(*synth, wrong).status().message()),
              HasSubstr("the registration has 10 vertices"));
  NonrigidResult blind = *reg;
  std::fill(blind.matched.begin(), blind.matched.end(), 0);
  EXPECT_THAT(std::string(FillHoles(*synth, blind).status().message()),
              HasSubstr("template faces lie on the scan"));
}

}  // namespace
}  // namespace scape
