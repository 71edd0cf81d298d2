#include "core/measure/shape_controls.h"

#include <memory>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/body/synthesizer.h"
#include "core/measure/measurements.h"
#include "tests/testing/small_model.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

// A small procedural body model (learned once) with its shape controls.
class ShapeControlsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto learned = testing::SmallProceduralModel(12, 40, 8);
    ASSERT_TRUE(learned.ok()) << learned.status();
    auto model = std::make_shared<ScapeModel>(std::move(*learned));
    ShapeControlOptions co;
    co.samples = 120;
    auto controls = LearnShapeControls(*model, co);
    ASSERT_TRUE(controls.ok()) << controls.status();
    model->controls = std::move(*controls);
    ASSERT_TRUE(model->Validate().ok()) << model->Validate();
    model_ = new std::shared_ptr<const ScapeModel>(model);
  }
  static void TearDownTestSuite() {
    delete model_;
    model_ = nullptr;
  }
  void SetUp() override {
    ASSERT_NE(model_, nullptr);
    synth_ = Synthesizer::Create(*model_).value();
  }
  const ScapeModel& model() const { return **model_; }
  int Part(const char* name) const { return model().skeleton.FindJoint(name); }

  static std::shared_ptr<const ScapeModel>* model_;
  std::unique_ptr<Synthesizer> synth_;
};
std::shared_ptr<const ScapeModel>* ShapeControlsTest::model_ = nullptr;

TEST_F(ShapeControlsTest, PartBetasShapeEachPartsFaces) {
  const int nj = model().skeleton.NumJoints();
  BodyParams p;
  p.body_pose = Eigen::VectorXd::Zero(model().skeleton.NumPoseDofs());
  p.betas = Eigen::VectorXd::LinSpaced(model().NumBetas(), -1, 1);
  BodyMesh uniform, rows, head_only;
  ASSERT_TRUE(synth_->Synthesize(p, &uniform).ok());
  // Every part given the same betas: the body of those betas, bit for bit.
  BodyParams q = p;
  q.betas.resize(0);
  q.part_betas = p.betas.transpose().replicate(nj, 1);
  ASSERT_TRUE(synth_->Synthesize(q, &rows).ok());
  EXPECT_EQ((rows.vertices - uniform.vertices).cwiseAbs().maxCoeff(), 0.0);
  // Only the head's betas changed: the head's shape changes, the far foot's does not.
  q.part_betas.row(Part("head")).setConstant(2.0);
  ASSERT_TRUE(synth_->Synthesize(q, &head_only).ok());
  const TriMesh a{uniform.vertices, model().template_mesh.faces};
  const double head = PartShapeChange(a, head_only.vertices, model().face_part, Part("head"));
  const double foot = PartShapeChange(a, head_only.vertices, model().face_part, Part("l_foot"));
  EXPECT_GT(head, 2e-4);
  EXPECT_LT(foot, 0.01 * head);
  // Bad sizes are named.
  q.part_betas.resize(nj - 1, model().NumBetas());
  EXPECT_THAT(std::string(synth_->Synthesize(q, &rows).message()), HasSubstr("part_betas"));
  q.part_betas = Eigen::MatrixXd::Constant(nj, 1, std::nan(""));
  EXPECT_THAT(std::string(synth_->Synthesize(q, &rows).message()), HasSubstr("not finite"));
}

TEST_F(ShapeControlsTest, MapsCoverEveryPartWithItsOwnControls) {
  const ShapeControlMaps& c = model().controls;
  ASSERT_EQ(c.names.size(), ShapeControlSpecs().size());
  EXPECT_EQ(c.names[0], "height");
  EXPECT_EQ(c.names[1], "weight");
  ASSERT_EQ(c.part_inputs.size(), static_cast<size_t>(model().skeleton.NumJoints()));
  const auto has = [&](const char* part, int control) {
    const auto& in = c.part_inputs[Part(part)];
    return std::find(in.begin(), in.end(), control) != in.end();
  };
  const int leg = 3, arm = 2;
  ASSERT_EQ(c.names[leg], "leg_length");
  ASSERT_EQ(c.names[arm], "arm_length");
  EXPECT_TRUE(has("l_thigh", leg));
  EXPECT_TRUE(has("r_shin", leg));
  EXPECT_FALSE(has("head", leg));
  EXPECT_FALSE(has("chest", leg));
  EXPECT_FALSE(has("l_forearm", leg));
  EXPECT_TRUE(has("l_forearm", arm));
  EXPECT_FALSE(has("l_shin", arm));
  // The training bodies: adult heights and weights with some spread.
  EXPECT_GT(c.mean[0], 1.4);
  EXPECT_LT(c.mean[0], 2.0);
  EXPECT_GT(c.stddev[0], 0.01);
  EXPECT_GT(c.mean[1], 40);
  EXPECT_LT(c.mean[1], 120);
  EXPECT_NEAR(c.correlation(0, 0), 1.0, 1e-9);
}

// Held-out bodies of the model's shape space: asking for their measurements gives bodies that
// measure so, within the tolerances, with either map.
TEST_F(ShapeControlsTest, RequestedMeasurementsAreMet) {
  const ShapeControlMaps& c = model().controls;
  for (int trial = 0; trial < 2; ++trial) {
    Eigen::VectorXd betas = Eigen::VectorXd::Zero(model().NumBetas());
    betas[0] = trial == 0 ? 1.2 : -0.9;
    betas[1] = trial == 0 ? -0.7 : 0.8;
    betas[2] = 0.5;
    const auto truth = MeasureBody(*synth_, betas);
    ASSERT_TRUE(truth.ok()) << truth.status();
    const Eigen::VectorXd want = ControlValues(*truth);
    for (ControlMapKind kind : {ControlMapKind::kPartRestricted, ControlMapKind::kUnrestricted}) {
      ControlRequest r;
      r.kind = kind;
      for (size_t i = 0; i < c.names.size(); ++i) r.values[c.names[i]] = want[i];
      const auto body = ShapeFromControls(*synth_, r);
      ASSERT_TRUE(body.ok()) << body.status();
      for (size_t i = 0; i < c.names.size(); ++i) {
        const double tol = c.names[i] == "weight"                          ? 1.0
                           : c.names[i].find("girth") != std::string::npos ? 0.010
                                                                           : 0.005;
        EXPECT_NEAR(body->measured[i], want[i], tol) << c.names[i] << " trial " << trial;
      }
      EXPECT_EQ(body->shape.part_betas.size() > 0, kind == ControlMapKind::kPartRestricted);
    }
  }
}

// A height alone: the body is that tall and the rest is the most likely for that height (taller
// bodies of the model are heavier).
TEST_F(ShapeControlsTest, ControlsNotGivenAreCompleted) {
  const ShapeControlMaps& c = model().controls;
  ControlRequest r;
  r.values["height"] = c.mean[0] + c.stddev[0];
  const auto tall = ShapeFromControls(*synth_, r);
  ASSERT_TRUE(tall.ok()) << tall.status();
  EXPECT_NEAR(tall->measured[0], r.values["height"], 0.005);
  EXPECT_TRUE(tall->given[0]);
  EXPECT_FALSE(tall->given[1]);
  EXPECT_NEAR(tall->requested[1], c.mean[1] + c.correlation(1, 0) * c.stddev[1],
              1e-3 * c.stddev[1]);
  r.values["height"] = c.mean[0] - c.stddev[0];
  const auto short_body = ShapeFromControls(*synth_, r);
  ASSERT_TRUE(short_body.ok()) << short_body.status();
  EXPECT_LT(short_body->measured[0], tall->measured[0] - c.stddev[0]);
}

// The seed's Fig. 16: a leg-length change moves the legs but leaves the head, the chest and the
// arms as they were (each part's shape, after aligning it rigidly), which the unrestricted map
// does not.
TEST_F(ShapeControlsTest, LegLengthLeavesTheOtherPartsAlone) {
  const ShapeControlMaps& c = model().controls;
  const Eigen::VectorXd z0 = Eigen::VectorXd::Zero(c.names.size());
  Eigen::VectorXd z1 = z0;
  z1[3] = 0.03 / c.stddev[3];  // 3 cm longer legs
  double leak[2] = {0, 0}, legs[2] = {0, 0};
  for (int kind = 0; kind < 2; ++kind) {
    const ControlMapKind k =
        kind == 0 ? ControlMapKind::kPartRestricted : ControlMapKind::kUnrestricted;
    BodyParams a = MapControls(c, z0, k), b = MapControls(c, z1, k);
    a.body_pose = b.body_pose = Eigen::VectorXd::Zero(model().skeleton.NumPoseDofs());
    BodyMesh ma, mb;
    ASSERT_TRUE(synth_->Synthesize(a, &ma).ok());
    ASSERT_TRUE(synth_->Synthesize(b, &mb).ok());
    const TriMesh ta{ma.vertices, model().template_mesh.faces};
    for (const char* part : {"head", "chest", "l_upper_arm", "r_forearm", "l_hand"})
      leak[kind] =
          std::max(leak[kind], PartShapeChange(ta, mb.vertices, model().face_part, Part(part)));
    legs[kind] = PartShapeChange(ta, mb.vertices, model().face_part, Part("l_shin"));
  }
  EXPECT_LT(leak[0], 1e-3);
  EXPECT_LT(leak[0], leak[1]);
  EXPECT_GT(legs[0], 1e-3);  // the shin itself got longer
}

TEST_F(ShapeControlsTest, KnownMeasurementsBecomeASubspaceOfBetas) {
  const ShapeControlMaps& c = model().controls;
  const double height = c.mean[0] + 0.8 * c.stddev[0];
  const auto constraint = KnownMeasurementConstraint(c, {{"height", height}}, 6);
  ASSERT_TRUE(constraint.ok()) << constraint.status();
  ASSERT_EQ(constraint->offset.size(), 6);
  // Any betas, moved into the subspace, make a body of that height (to the linear model's
  // accuracy); the subspace is idempotent.
  for (int trial = 0; trial < 3; ++trial) {
    const Eigen::VectorXd raw = Eigen::VectorXd::Random(6) * 1.5;
    const Eigen::VectorXd in = constraint->Apply(raw);
    EXPECT_NEAR((constraint->Apply(in) - in).norm(), 0, 1e-9);
    const double linear = c.measure_map(0, 0) + c.measure_map.row(0).segment(1, 6).dot(in);
    EXPECT_NEAR(linear, height, 1e-9);
    const auto m = MeasureBody(*synth_, in);
    ASSERT_TRUE(m.ok()) << m.status();
    EXPECT_NEAR(m->height, height, 0.01) << trial;
  }
  // More betas than the fit searches are kept as they are.
  const Eigen::VectorXd longer = Eigen::VectorXd::Ones(8);
  EXPECT_EQ(constraint->Apply(longer).tail(2), Eigen::VectorXd::Ones(2));
  EXPECT_TRUE(KnownMeasurementConstraint(c, {}, 6)->empty());
  EXPECT_THAT(std::string(KnownMeasurementConstraint(c, {{"shoe_size", 44}}, 6).status().message()),
              HasSubstr("'shoe_size' is not a control"));
}

TEST_F(ShapeControlsTest, BadRequestsAreNamed) {
  ControlRequest r;
  r.values["height"] = 3.5;
  EXPECT_THAT(std::string(ShapeFromControls(*synth_, r).status().message()),
              HasSubstr("height = 3.5 m is outside what the model can make"));
  r.values = {{"wingspan", 1.8}};
  EXPECT_THAT(std::string(ShapeFromControls(*synth_, r).status().message()),
              HasSubstr("'wingspan' is not a control (height, weight"));
  // A model without controls.
  auto bare = std::make_shared<ScapeModel>(model());
  bare->controls = ShapeControlMaps();
  const auto bare_synth = Synthesizer::Create(bare);
  ASSERT_TRUE(bare_synth.ok());
  r.values = {{"height", 1.8}};
  EXPECT_EQ(ShapeFromControls(**bare_synth, r).status().code(),
            absl::StatusCode::kFailedPrecondition);
  // Parsing.
  const auto parsed = ParseControlValues("height=1.85, weight=80");
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->at("height"), 1.85);
  EXPECT_EQ(parsed->at("weight"), 80);
  EXPECT_THAT(std::string(ParseControlValues("height").status().message()),
              HasSubstr("name=value"));
  EXPECT_THAT(std::string(ParseControlValues("height=tall").status().message()),
              HasSubstr("height: 'tall' is not a number"));
  EXPECT_THAT(std::string(ParseControlValues("height=1.8,height=1.9").status().message()),
              HasSubstr("given twice"));
  EXPECT_THAT(std::string(ParseControlValues("shoe=44").status().message()),
              HasSubstr("'shoe' is not a control"));
  // Model validation of the maps.
  ScapeModel broken = model();
  broken.controls.stddev[2] = 0;
  EXPECT_THAT(std::string(broken.Validate().message()), HasSubstr("controls."));
  broken = model();
  broken.controls.part_map[4].resize(2, 2);
  EXPECT_THAT(std::string(broken.Validate().message()), HasSubstr("controls.parts[4].map"));
}

}  // namespace
}  // namespace scape
