#include "core/register/scan_registration.h"

#include <cmath>
#include <filesystem>
#include <memory>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/LU>

#include "core/body/human_skeleton.h"
#include "core/geometry/mesh_io.h"
#include "core/geometry/primitives.h"
#include "core/geometry/remesh.h"
#include "tests/testing/small_model.h"
#include "tests/testing/test_util.h"

namespace scape {
namespace {

using ::testing::HasSubstr;
using Vec3 = Eigen::Vector3d;

TEST(ScanRotationTest, TakesTheUpAxisOntoZRightHanded) {
  for (const std::string up : {"x", "y", "z", "-x", "-y", "-z"}) {
    auto r = ScanRotation(up);
    ASSERT_TRUE(r.ok()) << up;
    EXPECT_NEAR(r->determinant(), 1.0, 1e-12) << up;
    Vec3 file_up = Vec3::Zero();
    file_up[std::string("xyz").find(up.back())] = up.size() == 2 ? -1 : 1;
    EXPECT_NEAR((*r * file_up - Vec3::UnitZ()).norm(), 0, 1e-12) << up;
  }
  EXPECT_TRUE(ScanRotation("z")->isIdentity());
  EXPECT_THAT(std::string(ScanRotation("up").status().message()), HasSubstr("expected x, y, z"));
}

// A small procedural body model (learned once), a posed and shaped body of it turned 115° away
// from the model's heading, and that body remeshed into another topology: the scan.
class ScanRegistrationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto learned = testing::SmallProceduralModel(40, 40, 6);
    ASSERT_TRUE(learned.ok()) << learned.status();
    model_ = new std::shared_ptr<const ScapeModel>(
        std::make_shared<const ScapeModel>(std::move(*learned)));
  }
  static void TearDownTestSuite() {
    delete model_;
    model_ = nullptr;
  }

  void SetUp() override {
    ASSERT_NE(model_, nullptr);
    const ScapeModel& model = **model_;
    synth_ = Synthesizer::Create(*model_).value();
    truth_.transl = Vec3(0.3, -0.2, 0.05);
    truth_.global_orient = Vec3(0, 0, 2.0);
    truth_.body_pose = RelaxedPose(model.skeleton);
    const Skeleton& sk = model.skeleton;
    // Bend the left elbow and swing the right hip forward (moderately: limbs bent far from the
    // relaxed pose can trap the model fit's closest points in a local minimum).
    truth_.body_pose[sk.DofOffset(sk.FindJoint("l_forearm"))] += 0.3;
    truth_.body_pose[sk.DofOffset(sk.FindJoint("r_thigh"))] += 0.15;
    truth_.betas = Eigen::VectorXd::Zero(6);
    truth_.betas.head(3) << 0.8, -0.5, 0.4;
    BodyMesh body;
    ASSERT_TRUE(synth_->Synthesize(truth_, &body).ok());
    truth_vertices_ = body.vertices;
    RemeshOptions ro;
    ro.target_edge_length = 0.02;
    ro.iterations = 5;
    // Projected onto the body's surface, so that the scan is that surface in another topology.
    const SurfaceIndex surface =
        SurfaceIndex::Build(TargetSurface{body.vertices, {}, model.template_mesh.faces}, "body")
            .value();
    const auto onto_body = [&surface](const Vec3& p) {
      SurfaceMatch m;
      surface.Closest(p, Vec3::UnitZ(), -2.0, &m, 16);
      return m.point;
    };
    scan_ =
        IsotropicRemesh(TriMesh{body.vertices, model.template_mesh.faces}, ro, onto_body).value();
    dir_ = std::filesystem::path(::testing::TempDir()) / "scan_registration_test";
    std::filesystem::create_directories(dir_);
  }

  int NumVertices() const { return (*model_)->NumVertices(); }
  const Faces& ModelFaces() const { return (*model_)->template_mesh.faces; }

  // The scan written in millimetres with +Y up (file axes: model x → file z, y → x, z → y).
  std::string WriteMillimetreYUpScan() const {
    TriMesh file = scan_;
    for (int i = 0; i < file.NumVertices(); ++i) {
      const Vec3 p = scan_.vertices.row(i).transpose();
      file.vertices.row(i) = 1000 * Eigen::RowVector3d(p.y(), p.z(), p.x());
    }
    const std::string path = (dir_ / "scan_mm.ply").string();
    EXPECT_TRUE(WritePly(path, file).ok());
    return path;
  }

  static std::shared_ptr<const ScapeModel>* model_;
  std::unique_ptr<Synthesizer> synth_;
  BodyParams truth_;
  Vertices truth_vertices_;
  TriMesh scan_;
  std::filesystem::path dir_;
};

std::shared_ptr<const ScapeModel>* ScanRegistrationTest::model_ = nullptr;

TEST_F(ScanRegistrationTest, ReadsAnyUnitAndUpAxisAndRefusesAMissingUnit) {
  const std::string path = WriteMillimetreYUpScan();
  auto no_unit = ReadScan(path, {0.0, "y"});
  ASSERT_FALSE(no_unit.ok());
  EXPECT_THAT(std::string(no_unit.status().message()), HasSubstr(path));
  EXPECT_THAT(std::string(no_unit.status().message()), HasSubstr("unit"));
  auto scan = ReadScan(path, {0.001, "y"});
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_LT((scan->points - scan_.vertices).cwiseAbs().maxCoeff(), 1e-6);
  // A point cloud (no faces) is refused with the reason.
  const std::string cloud = (dir_ / "cloud.ply").string();
  ASSERT_TRUE(WritePly(cloud, TriMesh{scan_.vertices, Faces(0, 3)}).ok());
  auto no_faces = ReadScan(cloud, {});
  ASSERT_FALSE(no_faces.ok());
  EXPECT_THAT(std::string(no_faces.status().message()), HasSubstr("no faces"));
}

TEST_F(ScanRegistrationTest, LandmarkFilesAreCheckedEntryByEntry) {
  const TargetSurface scan{scan_.vertices, {}, scan_.faces};
  const std::string good = (dir_ / "good.json").string();
  testing::WriteText(good, R"({"landmarks": [{"source_vertex": 3, "target_vertex": 5},
      {"source_vertex": 7, "target_point": [1000, 2000, 3000]}]})");
  // File axes +Y up, millimetres: (1000, 2000, 3000) mm is model (3, 1, 2) m.
  auto marks = ReadLandmarks(good, NumVertices(), scan, *ScanRotation("y"), 0.001);
  ASSERT_TRUE(marks.ok()) << marks.status();
  ASSERT_EQ(marks->size(), 2u);
  EXPECT_EQ((*marks)[0].source_vertex, 3);
  EXPECT_EQ((*marks)[0].target, scan_.vertices.row(5).transpose());
  EXPECT_NEAR(((*marks)[1].target - Vec3(3, 1, 2)).norm(), 0, 1e-12);

  const std::string bad = (dir_ / "bad.json").string();
  testing::WriteText(bad, R"({"landmarks": [{"source_vertex": 3, "target_vertex": 5},
      {"source_vertex": 99999, "target_vertex": 1}]})");
  auto out_of_range = ReadLandmarks(bad, NumVertices(), scan, Eigen::Matrix3d::Identity(), 1);
  ASSERT_FALSE(out_of_range.ok());
  EXPECT_THAT(std::string(out_of_range.status().message()), HasSubstr("landmark 1"));
  EXPECT_THAT(std::string(out_of_range.status().message()), HasSubstr("99999"));
  testing::WriteText(bad, R"({"landmarks": [{"source_vertex": 3, "target_point": [1, "x", 2]}]})");
  EXPECT_FALSE(ReadLandmarks(bad, NumVertices(), scan, Eigen::Matrix3d::Identity(), 1).ok());
  testing::WriteText(bad, "not json");
  EXPECT_THAT(
      std::string(ReadLandmarks(bad, 10, scan, Eigen::Matrix3d::Identity(), 1).status().message()),
      HasSubstr("not JSON"));
}

// The whole chain on a scan in another topology, unit and up axis, turned 115° away from the
// model's heading: automatic markers from the model fit, then the non-rigid registration; each
// template vertex must land where the truth body has it.
TEST_F(ScanRegistrationTest, BringsAScanIntoTheTemplatesCorrespondence) {
  auto surface = ReadScan(WriteMillimetreYUpScan(), {0.001, "y"});
  ASSERT_TRUE(surface.ok()) << surface.status();
  auto scan = SurfaceIndex::Build(*surface, "scan");
  ASSERT_TRUE(scan.ok()) << scan.status();
  ScanRegistrationOptions o;
  o.betas = 6;
  o.markers = 32;
  auto r = RegisterScan(*synth_, *scan, {}, o);
  ASSERT_TRUE(r.ok()) << r.status();
  const double model_fit_error = (r->model_fit - truth_vertices_).rowwise().norm().mean();
  const double error = (r->registration.vertices - truth_vertices_).rowwise().norm().mean();
  EXPECT_LT(model_fit_error, 0.01);
  EXPECT_LT(error, 0.006);
  EXPECT_LT(r->registration.distance.mean(), 0.002);
  EXPECT_GE(r->markers.size(), 12u);
}

TEST_F(ScanRegistrationTest, AScanFarFromTheModelIsAnEmptyOverlap) {
  // A 5 m sphere around the body: every model vertex is metres from its surface.
  const TriMesh far = UvSphere(truth_vertices_.colwise().mean().transpose(), 5.0, 24, 12);
  auto scan = SurfaceIndex::Build(TargetSurface{far.vertices, {}, far.faces}, "far");
  ASSERT_TRUE(scan.ok());
  ScanRegistrationOptions o;
  o.headings = 1;
  o.rounds = 1;
  auto r = RegisterScan(*synth_, *scan, {}, o);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(std::string(r.status().message()), HasSubstr("do not overlap"));
}

}  // namespace
}  // namespace scape
