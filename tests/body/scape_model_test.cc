#include "core/body/scape_model.h"

#include <functional>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "core/databases/tube_model.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

ScapeModel Small() {
  TubeModelOptions o;
  o.rings = 12;
  o.segments = 10;
  o.parts = 3;
  o.betas = 3;
  return MakeTubeModel(o).value();
}

struct Corruption {
  std::string name;
  std::function<void(ScapeModel*)> apply;
  std::string message;
};

void PrintTo(const Corruption& c, std::ostream* os) { *os << c.name; }

class ScapeModelValidation : public ::testing::TestWithParam<Corruption> {};

TEST_P(ScapeModelValidation, RejectsWithItsOwnMessage) {
  ScapeModel m = Small();
  ASSERT_TRUE(m.Validate().ok()) << m.Validate();
  GetParam().apply(&m);
  const absl::Status s = m.Validate();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), HasSubstr(GetParam().message));
}

INSTANTIATE_TEST_SUITE_P(
    AllFields, ScapeModelValidation,
    ::testing::Values(
        Corruption{"units", [](ScapeModel* m) { m->units = "mm"; }, "units: 'mm'"},
        Corruption{"up", [](ScapeModel* m) { m->up = Eigen::Vector3d(0, 0, 2); },
                   "up: must be a unit"},
        Corruption{"vertex_nan", [](ScapeModel* m) { m->template_mesh.vertices(5, 1) = NAN; },
                   "vertex 5 is not finite"},
        Corruption{"face_index", [](ScapeModel* m) { m->template_mesh.faces(7, 2) = 100000; },
                   "face 7 vertex index 100000 out of range"},
        Corruption{
            "face_repeat",
            [](ScapeModel* m) { m->template_mesh.faces(3, 1) = m->template_mesh.faces(3, 0); },
            "face 3 repeats a vertex"},
        Corruption{"disconnected",
                   [](ScapeModel* m) {
                     // Add a separate triangle.
                     const int n = m->NumVertices();
                     m->template_mesh.vertices.conservativeResize(n + 3, 3);
                     m->template_mesh.vertices.bottomRows(3) = Eigen::Matrix3d::Identity() * 5;
                     const int f = m->NumFaces();
                     m->template_mesh.faces.conservativeResize(f + 1, 3);
                     m->template_mesh.faces.row(f) << n, n + 1, n + 2;
                   },
                   "2 connected parts"},
        Corruption{"face_part_size", [](ScapeModel* m) { m->face_part.pop_back(); }, "face_part: "},
        Corruption{"face_part_range", [](ScapeModel* m) { m->face_part[4] = 3; },
                   "face_part[4] = 3 out of range"},
        Corruption{"offsets_size", [](ScapeModel* m) { m->pose_joint_offsets.pop_back(); },
                   "pose_joint_offsets: "},
        Corruption{"offsets_decrease",
                   [](ScapeModel* m) { m->pose_joint_offsets[2] = m->pose_joint_offsets[1] - 1; },
                   "decreases"},
        Corruption{"pose_joint_adjacency",
                   [](ScapeModel* m) {
                     // Face 0 is in part 0 (joints 1 adjacent); point it at joint 2.
                     for (int i = m->pose_joint_offsets[0]; i < m->pose_joint_offsets[1]; ++i)
                       m->pose_joints[i] = 2;
                   },
                   "not adjacent to its part"},
        Corruption{"pose_coeffs_size", [](ScapeModel* m) { m->pose_coeffs.pop_back(); },
                   "pose_coeffs: "},
        Corruption{"pose_coeffs_nan", [](ScapeModel* m) { m->pose_coeffs[17] = INFINITY; },
                   "pose_coeffs[17] is not finite"},
        Corruption{
            "shape_mean_size",
            [](ScapeModel* m) { m->shape_mean.conservativeResize(m->shape_mean.size() - 1); },
            "shape_mean: "},
        Corruption{"shape_mean_nan", [](ScapeModel* m) { m->shape_mean[8] = NAN; },
                   "shape_mean[8] is not finite"},
        Corruption{"shape_basis_size",
                   [](ScapeModel* m) { m->shape_basis.conservativeResize(Eigen::NoChange, 2); },
                   "shape_basis: "},
        Corruption{"shape_basis_nan", [](ScapeModel* m) { m->shape_basis(4, 1) = NAN; },
                   "entry 4 of component 1 is not finite"},
        Corruption{"shape_basis_norm", [](ScapeModel* m) { m->shape_basis.col(2) *= 2; },
                   "component 2 is not unit"},
        Corruption{"shape_stddev", [](ScapeModel* m) { m->shape_stddev[1] = -1; },
                   "shape_stddev[1] = -1"},
        Corruption{"regressor_size",
                   [](ScapeModel* m) { m->joint_regressor.resize(2, m->NumVertices()); },
                   "joint_regressor: 2 by"},
        Corruption{"regressor_sum", [](ScapeModel* m) { m->joint_regressor.coeffs()[0] += 0.5; },
                   "sum to"}),
    [](const ::testing::TestParamInfo<Corruption>& info) { return info.param.name; });

TEST(ScapeModel, PoseFeaturesAreRMinusIdentityRowMajor) {
  double f[kPoseFeaturesPerJoint];
  PoseFeatures(Eigen::Matrix3d::Identity(), f);
  for (double v : f) EXPECT_EQ(v, 0.0);
  const Eigen::Matrix3d r =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  PoseFeatures(r, f);
  for (int i = 0; i < 9; ++i) EXPECT_EQ(f[i], r(i / 3, i % 3) - (i % 4 == 0 ? 1.0 : 0.0)) << i;
}

TEST(ScapeModel, PoseCoeffLayoutHasNineFeaturesPerJoint) {
  ScapeModel m = Small();
  for (int joints : {0, 1, 2}) {
    SetIdentityPoseRegressors(&m, joints);
    ASSERT_TRUE(m.Validate().ok()) << m.Validate();
    size_t offset = 0;
    for (int k = 0; k < m.NumFaces(); ++k) {
      EXPECT_EQ(m.NumPoseFeatures(k), 1 + 9 * m.NumPoseJoints(k));
      ASSERT_EQ(m.PoseCoeffOffset(k), offset) << "face " << k;
      const int nk = m.NumPoseFeatures(k);
      // Identity regressors: the constant column holds vec(I), the slopes are 0.
      for (int r = 0; r < 9; ++r)
        for (int c = 0; c < nk; ++c)
          EXPECT_EQ(m.pose_coeffs[offset + r * nk + c], (c == 0 && r % 4 == 0) ? 1.0 : 0.0);
      offset += 9 * static_cast<size_t>(nk);
    }
    EXPECT_EQ(m.NumPoseCoeffs(), offset);
    EXPECT_EQ(m.pose_coeffs.size(), offset);
  }
}

TEST(ScapeModel, AffineWeightsReproduceThePointAndFollowAffineMaps) {
  Vertices v(6, 3);
  v << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1, 0.3, 0.2, 0.9;
  const std::vector<int> ids = {0, 1, 2, 3, 4, 5};
  const Eigen::Vector3d target(0.4, 0.3, 0.2);
  const Eigen::VectorXd w = AffineWeights(v, ids, target);
  EXPECT_NEAR(w.sum(), 1.0, 1e-12);
  EXPECT_NEAR((v.transpose() * w - target).norm(), 0, 1e-12);
  Eigen::Matrix3d a;
  a << 2, 0.1, 0, 0, 1, 0.3, 0.2, 0, 0.5;
  const Eigen::Vector3d t(1, -2, 3);
  const Vertices moved = (v * a.transpose()).rowwise() + t.transpose();
  EXPECT_NEAR((moved.transpose() * w - (a * target + t)).norm(), 0, 1e-12);
}

}  // namespace
}  // namespace scape
