#include "proto/model_io.h"

#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/body/synthesizer.h"
#include "core/databases/tube_model.h"
#include "tests/testing/test_util.h"

namespace scape {
namespace {

using ::testing::HasSubstr;
using testing::TempDir;

ScapeModel Small() {
  TubeModelOptions o;
  o.rings = 20;
  o.segments = 16;
  o.parts = 4;
  o.betas = 4;
  o.seed = 21;
  return MakeTubeModel(o).value();
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

TEST(ModelIo, SaveLoadGivesIdenticalSynthesis) {
  TempDir dir;
  const ScapeModel model = Small();
  ASSERT_TRUE(SaveModel(model, dir.File("m.scape")).ok());
  auto loaded = LoadModel(dir.File("m.scape"));
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(loaded->metadata, model.metadata);
  EXPECT_EQ(loaded->skeleton.NumPoseDofs(), model.skeleton.NumPoseDofs());
  EXPECT_EQ(loaded->pose_joint_offsets, model.pose_joint_offsets);
  EXPECT_EQ(loaded->pose_joints, model.pose_joints);
  EXPECT_EQ(loaded->pose_coeffs, model.pose_coeffs);
  auto a = Synthesizer::Create(std::make_shared<const ScapeModel>(model)).value();
  auto b = Synthesizer::Create(std::make_shared<const ScapeModel>(*loaded)).value();
  std::mt19937_64 rng(1);
  std::normal_distribution<double> n;
  for (int trial = 0; trial < 3; ++trial) {
    BodyParams p;
    p.body_pose = Eigen::VectorXd(model.skeleton.NumPoseDofs());
    for (int i = 0; i < p.body_pose.size(); ++i) p.body_pose[i] = 0.5 * n(rng);
    p.betas = Eigen::VectorXd::Constant(model.NumBetas(), n(rng));
    p.global_orient = Eigen::Vector3d(n(rng), n(rng), n(rng));
    p.transl = Eigen::Vector3d(n(rng), n(rng), n(rng));
    BodyMesh ma, mb;
    ASSERT_TRUE(a->Synthesize(p, &ma).ok());
    ASSERT_TRUE(b->Synthesize(p, &mb).ok());
    EXPECT_EQ(ma.vertices, mb.vertices);
    EXPECT_EQ(ma.joints, mb.joints);
  }
}

// Shape controls of arbitrary values (the file stores whatever maps a model has).
ShapeControlMaps SomeControls(const ScapeModel& model) {
  ShapeControlMaps c;
  const int k = model.NumBetas(), nj = model.skeleton.NumJoints();
  c.names = ShapeControlNames();
  const int nc = static_cast<int>(c.names.size());
  c.mean = Eigen::VectorXd::LinSpaced(nc, 0.5, 70);
  c.stddev = Eigen::VectorXd::LinSpaced(nc, 0.02, 9);
  c.correlation = Eigen::MatrixXd::Identity(nc, nc);
  c.correlation(0, 1) = c.correlation(1, 0) = 0.6;
  for (int j = 0; j < nj; ++j) {
    c.part_inputs.push_back(j % 2 == 0 ? std::vector<int>{0} : std::vector<int>{0, 1});
    c.part_map.push_back(Eigen::MatrixXd::Random(k, 1 + c.part_inputs.back().size()));
  }
  c.unrestricted_map = Eigen::MatrixXd::Random(k, 1 + nc);
  c.measure_map = Eigen::MatrixXd::Random(nc, 1 + k);
  return c;
}

TEST(ModelIo, ShapeControlsSurviveSaveAndLoad) {
  TempDir dir;
  ScapeModel model = Small();
  model.controls = SomeControls(model);
  ASSERT_TRUE(SaveModel(model, dir.File("c.scape")).ok());
  const auto loaded = LoadModel(dir.File("c.scape"));
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  const ShapeControlMaps &a = model.controls, &b = loaded->controls;
  EXPECT_EQ(b.names, a.names);
  EXPECT_EQ(b.mean, a.mean);
  EXPECT_EQ(b.stddev, a.stddev);
  EXPECT_EQ(b.correlation, a.correlation);
  EXPECT_EQ(b.part_inputs, a.part_inputs);
  ASSERT_EQ(b.part_map.size(), a.part_map.size());
  for (size_t j = 0; j < a.part_map.size(); ++j) EXPECT_EQ(b.part_map[j], a.part_map[j]);
  EXPECT_EQ(b.unrestricted_map, a.unrestricted_map);
  EXPECT_EQ(b.measure_map, a.measure_map);
  // A model without them stays without.
  EXPECT_TRUE(ModelFromProto(ModelToProto(Small()))->controls.empty());
  // Bad maps in a file are named.
  scape::v1::ScapeModelFile f = ModelToProto(model);
  f.mutable_controls()->mutable_parts(1)->mutable_map()->RemoveLast();
  EXPECT_THAT(std::string(ModelFromProto(f).status().message()),
              HasSubstr("controls.parts[1].map: "));
  f = ModelToProto(model);
  f.mutable_controls()->mutable_parts(0)->set_inputs(0, 9);
  EXPECT_THAT(std::string(ModelFromProto(f).status().message()),
              HasSubstr("controls.parts[0].inputs"));
  f = ModelToProto(model);
  f.mutable_controls()->mutable_stddev()->RemoveLast();
  EXPECT_THAT(std::string(ModelFromProto(f).status().message()), HasSubstr("controls.stddev"));
  // Names other than this build's controls, or in another order, are refused (the maps'
  // columns follow the names).
  f = ModelToProto(model);
  f.mutable_controls()->set_names(0, "weight");
  f.mutable_controls()->set_names(1, "height");
  EXPECT_THAT(std::string(ModelFromProto(f).status().message()), HasSubstr("controls.names"));
  f = ModelToProto(model);
  f.mutable_controls()->add_names("shoe_size");
  EXPECT_FALSE(ModelFromProto(f).ok());
  // A controls message without names is no controls.
  f = ModelToProto(model);
  f.mutable_controls()->clear_names();
  const auto none = ModelFromProto(f);
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_TRUE(none->controls.empty());
}

TEST(ModelIo, TruncatedAndCorruptFilesAreErrorsNotCrashes) {
  TempDir dir;
  ASSERT_TRUE(SaveModel(Small(), dir.File("m.scape")).ok());
  const std::string bytes = ReadBytes(dir.File("m.scape"));
  // Every truncation point on a coarse grid, and a few byte flips: each is an error.
  int errors = 0, cases = 0;
  for (size_t cut = 0; cut < bytes.size(); cut += bytes.size() / 97 + 1) {
    testing::WriteText(dir.File("t.scape"), bytes.substr(0, cut));
    ++cases;
    auto m = LoadModel(dir.File("t.scape"));
    if (!m.ok()) {
      ++errors;
      EXPECT_THAT(std::string(m.status().message()), HasSubstr("t.scape"));
    }
  }
  EXPECT_EQ(errors, cases);
  std::mt19937_64 rng(4);
  for (int i = 0; i < 50; ++i) {
    std::string flipped = bytes;
    flipped[rng() % flipped.size()] ^= static_cast<char>(1 + rng() % 255);
    testing::WriteText(dir.File("f.scape"), flipped);
    auto m = LoadModel(dir.File("f.scape"));  // may be OK when a value byte changed; must not crash
    if (m.ok()) {
      EXPECT_TRUE(m->Validate().ok());
    }
  }
  testing::WriteText(dir.File("junk.scape"), "this is not a model at all");
  EXPECT_FALSE(LoadModel(dir.File("junk.scape")).ok());
  auto missing = LoadModel(dir.File("none.scape"));
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
}

TEST(ModelIo, EachBadFileFieldHasItsOwnMessage) {
  const scape::v1::ScapeModelFile good = ModelToProto(Small());
  ASSERT_TRUE(ModelFromProto(good).ok()) << ModelFromProto(good).status();
  auto expect = [&](std::function<void(scape::v1::ScapeModelFile*)> corrupt,
                    const std::string& what) {
    scape::v1::ScapeModelFile f = good;
    corrupt(&f);
    auto m = ModelFromProto(f);
    ASSERT_FALSE(m.ok()) << what;
    EXPECT_THAT(std::string(m.status().message()), HasSubstr(what));
  };
  expect([](auto* f) { f->set_magic("png"); }, "magic: not a scape model file");
  expect([](auto* f) { f->set_format_version(7); }, "format_version: 7 is not supported");
  // A version-1 file (pose regressors on twists) asks for the model to be learned again.
  expect([](auto* f) { f->set_format_version(1); }, "re-learn the model with `scape learn`");
  expect([](auto* f) { f->mutable_up()->RemoveLast(); }, "up: 2 values");
  expect([](auto* f) { f->mutable_template_mesh()->mutable_vertices()->RemoveLast(); },
         "not a multiple of 3");
  expect([](auto* f) { f->mutable_template_mesh()->mutable_faces()->Set(4, -2); },
         "vertex index -2 out of range");
  expect([](auto* f) { f->mutable_joints(1)->mutable_rest_position()->RemoveLast(); },
         "joints[1].rest_position: 2 values");
  expect([](auto* f) { f->mutable_joints(1)->add_frame(1.0); }, "joints[1].frame: 1 values");
  expect([](auto* f) { f->mutable_joints(2)->mutable_dofs(0)->set_axis(5); },
         "joints[2].dofs: axis 5");
  expect([](auto* f) { f->mutable_joints(2)->set_parent(3); }, "cycle");
  expect([](auto* f) { f->mutable_pose()->mutable_coeffs()->RemoveLast(); }, "pose_coeffs: ");
  expect([](auto* f) { f->mutable_pose()->mutable_joints()->Set(0, 3); }, "not adjacent");
  expect([](auto* f) { f->mutable_shape()->mutable_mean()->RemoveLast(); }, "shape.mean: ");
  expect([](auto* f) { f->mutable_shape()->mutable_basis()->RemoveLast(); }, "shape.basis: ");
  expect([](auto* f) { f->mutable_shape()->set_stddev(0, 0.0); }, "shape_stddev[0] = 0");
  expect([](auto* f) { f->mutable_joint_regressor()->mutable_vertex()->Set(0, 1 << 20); },
         "joint_regressor.vertex[0]");
  expect([](auto* f) { f->mutable_joint_regressor()->mutable_joint()->Set(0, -1); },
         "joint_regressor.joint[0] = -1");
  expect([](auto* f) { f->mutable_joint_regressor()->mutable_weight()->RemoveLast(); },
         "differ in length");
  expect([](auto* f) { f->set_units("inch"); }, "units: 'inch'");
  expect([](auto* f) { f->mutable_face_part()->RemoveLast(); }, "face_part: ");
}

}  // namespace
}  // namespace scape
