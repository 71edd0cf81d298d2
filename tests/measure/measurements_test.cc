#include "core/measure/measurements.h"
#include "core/measure/sequence_shape.h"

#include <cmath>
#include <filesystem>
#include <memory>
#include <numbers>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/body/human_skeleton.h"
#include "core/databases/makehuman.h"
#include "core/databases/procedural_body.h"
#include "core/databases/tube_model.h"
#include "core/geometry/mesh_ops.h"
#include "core/geometry/primitives.h"
#include "tests/testing/test_util.h"

namespace scape {
namespace {

using ::testing::HasSubstr;
constexpr double kPi = std::numbers::pi;

// Appends a closed elliptic prism: an n-gon with radii rx, ry about (cx, cy), from z0 to z1, with
// fans for caps; faces outward.
void AddPrism(TriMesh* mesh, double cx, double cy, double rx, double ry, double z0, double z1,
              int n) {
  const int base = mesh->NumVertices();
  Vertices v(2 * n + 2, 3);
  for (int i = 0; i < n; ++i) {
    const double t = 2 * kPi * i / n;
    v.row(i) << cx + rx * std::cos(t), cy + ry * std::sin(t), z0;
    v.row(n + i) << cx + rx * std::cos(t), cy + ry * std::sin(t), z1;
  }
  v.row(2 * n) << cx, cy, z0;
  v.row(2 * n + 1) << cx, cy, z1;
  Faces f(4 * n, 3);
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    f.row(4 * i) << i, j, n + j;
    f.row(4 * i + 1) << i, n + j, n + i;
    f.row(4 * i + 2) << 2 * n, j, i;              // bottom cap, seen from below
    f.row(4 * i + 3) << 2 * n + 1, n + i, n + j;  // top cap
  }
  mesh->vertices.conservativeResize(base + v.rows(), 3);
  mesh->vertices.bottomRows(v.rows()) = v;
  mesh->faces.conservativeResize(mesh->NumFaces() + f.rows(), 3);
  mesh->faces.bottomRows(f.rows()) = f.array() + base;
}

// Perimeter and area of the n-gon inscribed in the ellipse with radii rx, ry (as AddPrism makes).
double PolygonPerimeter(double rx, double ry, int n) {
  double p = 0;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * kPi * i / n, b = 2 * kPi * (i + 1) / n;
    p += std::hypot(rx * (std::cos(b) - std::cos(a)), ry * (std::sin(b) - std::sin(a)));
  }
  return p;
}
double PolygonArea(double rx, double ry, int n) {
  return 0.5 * n * rx * ry * std::sin(2 * kPi / n);
}

TEST(ConvexHullPerimeter, IsTheTapeAroundThePoints) {
  // A 2 × 1 rectangle with points inside and on its edges.
  std::vector<Eigen::Vector2d> pts = {{0, 0}, {2, 0}, {2, 1}, {0, 1}, {1, 0.5}, {1, 0}, {0.3, 0.9}};
  EXPECT_NEAR(ConvexHullPerimeter(pts), 6.0, 1e-12);
  // A star's concave notches are bridged: the hull of a 5-point star is its outer pentagon.
  std::vector<Eigen::Vector2d> star;
  for (int i = 0; i < 10; ++i) {
    const double r = i % 2 == 0 ? 1.0 : 0.4, t = 2 * kPi * i / 10;
    star.emplace_back(r * std::cos(t), r * std::sin(t));
  }
  EXPECT_NEAR(ConvexHullPerimeter(star), 10 * std::sin(kPi / 5), 1e-12);
  EXPECT_NEAR(ConvexHullPerimeter({{0, 0}, {3, 4}, {1.5, 2}}), 10.0, 1e-12);  // collinear
  EXPECT_EQ(ConvexHullPerimeter({{1, 1}, {1, 1}}), 0.0);
  EXPECT_EQ(ConvexHullPerimeter({}), 0.0);
}

TEST(ConvexHullPerimeter, IsExactForASectionsRepeatedAndCollinearPoints) {
  // A section has each cut point twice (once per face of the cut edge), equal up to rounding,
  // points on the hull's edges and points inside: the hull is the polygon's.
  const int n = 48;
  std::vector<Eigen::Vector2d> pts;
  const Eigen::Vector2d centre(0.3, -0.2);
  for (int i = 0; i < n; ++i) {
    const double t = 2 * kPi * i / n, u = 2 * kPi * (i + 1) / n;
    const Eigen::Vector2d p = centre + Eigen::Vector2d(0.15 * std::cos(t), 0.1 * std::sin(t));
    const Eigen::Vector2d q = centre + Eigen::Vector2d(0.15 * std::cos(u), 0.1 * std::sin(u));
    pts.push_back(p);
    pts.emplace_back(std::nextafter(p.x(), 1.0), std::nextafter(p.y(), -1.0));
    for (double s : {0.25, 0.5, 0.75}) pts.push_back((1 - s) * p + s * q);
    pts.push_back(0.5 * (p + centre));
  }
  EXPECT_NEAR(ConvexHullPerimeter(pts), PolygonPerimeter(0.15, 0.1, n), 1e-12);
}

TEST(SectionGirth, PrismAndSphereSectionsHaveTheirKnownPerimeters) {
  TriMesh prism;
  AddPrism(&prism, 0.1, -0.2, 0.15, 0.1, 0.0, 1.0, 48);
  EXPECT_EQ(HorizontalSection(prism, {}, 0.5).size(), 2u * 48 * 2);  // two cut edges per side face
  EXPECT_NEAR(SectionGirth(prism, {}, 0.37), PolygonPerimeter(0.15, 0.1, 48), 1e-12);
  EXPECT_EQ(SectionGirth(prism, {}, 1.2), 0.0);  // above the prism
  EXPECT_NEAR(SignedVolume(prism), PolygonArea(0.15, 0.1, 48), 1e-12);
  // The mask keeps only the side faces on the prism's +X half: the hull of their section.
  std::vector<bool> half(prism.NumFaces(), false);
  for (int i = 0; i < 12; ++i) half[4 * i] = half[4 * i + 1] = true;  // sides of angles [0, 90°]
  EXPECT_NEAR(SectionGirth(prism, half, 0.5),
              PolygonPerimeter(0.15, 0.1, 48) / 4 + std::hypot(0.15, 0.1), 1e-12);
  // A sphere of radius 0.2 cut at z = 0.1: a circle of radius √0.03 (inscribed polygon: −0.3%).
  const TriMesh sphere = UvSphere(Eigen::Vector3d::Zero(), 0.2, 80, 41);
  EXPECT_NEAR(SectionGirth(sphere, {}, 0.1), 2 * kPi * std::sqrt(0.03), 0.004);
}

TEST(HighestCrossingBelow, FindsTheFloorOfTheEnclosingPrism) {
  TriMesh mesh;
  AddPrism(&mesh, 0, 0, 0.2, 0.2, 0.5, 1.0, 16);
  AddPrism(&mesh, 0, 0, 0.1, 0.1, 0.0, 0.3, 16);  // below: crossed at 0.3 and 0.0
  auto z = HighestCrossingBelow(mesh, {0.01, 0.02, 0.7});
  ASSERT_TRUE(z.ok()) << z.status();
  EXPECT_NEAR(*z, 0.5, 1e-12);
  z = HighestCrossingBelow(mesh, {0.01, 0.02, 0.45});
  ASSERT_TRUE(z.ok()) << z.status();
  EXPECT_NEAR(*z, 0.3, 1e-12);
  EXPECT_EQ(HighestCrossingBelow(mesh, {0.5, 0.0, 0.7}).status().code(),
            absl::StatusCode::kNotFound);
}

// A body of stacked prisms with known measurements, in the human skeleton's parts.
struct PrismBody {
  TriMesh mesh;
  std::vector<int> face_part;
  Skeleton skeleton = *Skeleton::Create(HumanJoints());
  JointPositions joints;
  BodyMeasurements expected;

  PrismBody() {
    constexpr int n = 64;
    const auto add = [&](int part, double cx, double rx, double ry, double z0, double z1) {
      AddPrism(&mesh, cx, 0, rx, ry, z0, z1, n);
      face_part.resize(mesh.NumFaces(), part);
      expected.volume += PolygonArea(rx, ry, n) * (z1 - z0);
    };
    add(kPelvis, 0, 0.17, 0.12, 0.80, 1.00);
    add(kPelvis, 0, 0.13, 0.09, 1.00, 1.20);  // the waist
    add(kChest, 0, 0.16, 0.11, 1.20, 1.50);
    add(kHead, 0, 0.08, 0.09, 1.50, 1.75);
    for (double s : {-1.0, 1.0}) {
      add(s < 0 ? kLeftThigh : kRightThigh, 0.08 * s, 0.06, 0.06, 0.0, 0.80);  // inside the hips
    }
    // Arms: horizontal prisms along X, made as vertical ones and turned about Y.
    for (double s : {-1.0, 1.0}) {
      TriMesh arm;
      AddPrism(&arm, 0, 0, 0.04, 0.04, 0.17, 0.90, n);
      for (int v = 0; v < arm.NumVertices(); ++v) {
        const Eigen::Vector3d p = arm.vertices.row(v).transpose();
        arm.vertices.row(v) << s * p.z(), p.y(), 1.40 - s * p.x();
      }
      const int base = mesh.NumVertices();
      mesh.vertices.conservativeResize(base + arm.NumVertices(), 3);
      mesh.vertices.bottomRows(arm.NumVertices()) = arm.vertices;
      mesh.faces.conservativeResize(mesh.NumFaces() + arm.NumFaces(), 3);
      mesh.faces.bottomRows(arm.NumFaces()) = arm.faces.array() + base;
      face_part.resize(mesh.NumFaces(), s < 0 ? kLeftUpperArm : kRightUpperArm);
      expected.volume += PolygonArea(0.04, 0.04, n) * 0.73;
    }
    joints = JointPositions::Zero(kNumHumanParts, 3);
    for (int s = 0; s < 2; ++s) {
      const double x = s == 0 ? -1 : 1;
      joints.row(s == 0 ? kLeftThigh : kRightThigh) << 0.08 * x, 0, 0.90;
      joints.row(s == 0 ? kLeftUpperArm : kRightUpperArm) << 0.20 * x, 0, 1.40;
      joints.row(s == 0 ? kLeftHand : kRightHand) << 0.80 * x, 0, 1.40;
    }
    expected.height = 1.75;
    expected.arm_span = 1.80;
    expected.arm_length = 0.70;      // shoulder joint at |x| = 0.20 to the arm's end at 0.90
    expected.shoulder_width = 0.40;  // the upper-arm joints' spacing
    expected.leg_length = 0.80;  // the hips' floor: the legs are beside the midline
    // Torso length 0.5 above z = 0.9: hip band [0.825, 0.975], waist [0.975, 1.175] (the waist
    // prism and a bit of the hips), chest [1.175, 1.3] (a bit of the waist, then the chest; the
    // armpits at the arms' underside, z = 1.36, are further up).
    expected.hip_girth = PolygonPerimeter(0.17, 0.12, n);
    expected.waist_girth = PolygonPerimeter(0.13, 0.09, n);
    expected.chest_girth = PolygonPerimeter(0.16, 0.11, n);
  }
};

TEST(MeasureMesh, PrismBodyHasItsKnownMeasurements) {
  const PrismBody body;
  auto m = MeasureMesh(body.mesh, body.face_part, body.skeleton, body.joints);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_NEAR(m->height, body.expected.height, 1e-12);
  EXPECT_NEAR(m->arm_span, body.expected.arm_span, 1e-12);
  EXPECT_NEAR(m->leg_length, body.expected.leg_length, 1e-12);
  EXPECT_NEAR(m->hip_girth, body.expected.hip_girth, 1e-12);
  EXPECT_NEAR(m->waist_girth, body.expected.waist_girth, 1e-12);
  EXPECT_NEAR(m->chest_girth, body.expected.chest_girth, 1e-12);
  EXPECT_NEAR(m->volume, body.expected.volume, 1e-12);
  EXPECT_NEAR(m->arm_length, body.expected.arm_length, 1e-12);
  EXPECT_NEAR(m->shoulder_width, body.expected.shoulder_width, 1e-12);
  const auto list = MeasurementList(*m);
  ASSERT_EQ(list.size(), 9u);
  const char* names[] = {"height",    "arm_span", "leg_length", "chest_girth",   "waist_girth",
                         "hip_girth", "volume",   "arm_length", "shoulder_width"};
  for (int i = 0; i < 9; ++i) EXPECT_EQ(list[i].first, names[i]);
  EXPECT_EQ(list[2].second, m->leg_length);
  EXPECT_EQ(list[6].second, m->volume);
  EXPECT_EQ(list[8].second, m->shoulder_width);
}

TEST(MeasureMesh, BadInputNamesTheField) {
  const PrismBody body;
  std::vector<int> parts = body.face_part;
  parts.pop_back();
  EXPECT_THAT(MeasureMesh(body.mesh, parts, body.skeleton, body.joints).status().message(),
              HasSubstr("face_part"));
  EXPECT_THAT(MeasureMesh(body.mesh, body.face_part, body.skeleton, body.joints.topRows(3))
                  .status()
                  .message(),
              HasSubstr("joints has 3 rows"));
  JointPositions bad = body.joints;
  bad(kLeftHand, 0) = NAN;
  EXPECT_THAT(MeasureMesh(body.mesh, body.face_part, body.skeleton, bad).status().message(),
              HasSubstr("joints are not finite"));
  // Girths need trunk faces: all parts labelled head.
  const std::vector<int> heads(body.face_part.size(), kHead);
  EXPECT_THAT(MeasureMesh(body.mesh, heads, body.skeleton, body.joints).status().message(),
              HasSubstr("chest_girth"));
  MeasurementOptions o;
  o.slice_step = 0;
  EXPECT_THAT(
      MeasureMesh(body.mesh, body.face_part, body.skeleton, body.joints, o).status().message(),
      HasSubstr("slice_step"));
  o = MeasurementOptions();
  o.waist_band_hi = o.waist_band_lo;
  EXPECT_THAT(o.Validate().message(), HasSubstr("waist_band"));
  // A skeleton without the human joints' names.
  std::vector<Joint> joints = HumanJoints();
  joints[kLeftHand].name = "left_hand";
  const Skeleton renamed = *Skeleton::Create(joints);
  const auto s = MeasureMesh(body.mesh, body.face_part, renamed, body.joints);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.status().message(), HasSubstr("'l_hand'"));
}

// ---------------------------------------------------------------------------------------------
// The procedural generator's bodies, on a coarse template (2,000 vertices: a fraction of a second).

ProceduralBodyOptions SmallOptions() {
  ProceduralBodyOptions o;
  o.target_vertices = 2000;
  o.cell_size = 0.012;
  o.pose_count = 1;
  o.shape_subjects = 3;
  return o;
}

// A SCAPE model on `mesh` (the template, in whatever rest pose) with rigid parts (Q = I) and one
// shape component that scales the whole body by 1 + 0.1·β.
std::shared_ptr<const ScapeModel> ScalingModel(const TriMesh& mesh, const std::vector<int>& parts,
                                               const std::vector<Joint>& joints) {
  ScapeModel model;
  model.template_mesh = mesh;
  model.face_part = parts;
  model.skeleton = *Skeleton::Create(joints);
  SetIdentityPoseRegressors(&model, 0);
  const int nf = mesh.NumFaces();
  model.shape_mean.resize(9 * nf);
  for (int k = 0; k < nf; ++k) {
    model.shape_mean.segment<9>(9 * k) << 1, 0, 0, 0, 1, 0, 0, 0, 1;
  }
  const double norm = std::sqrt(3.0 * nf);
  model.shape_basis = model.shape_mean / norm;
  model.shape_stddev = Eigen::VectorXd::Constant(1, 0.1 * norm);
  EXPECT_TRUE(BuildJointRegressor(&model).ok());
  EXPECT_TRUE(model.Validate().ok()) << model.Validate();
  return std::make_shared<const ScapeModel>(std::move(model));
}

JointPositions RestJoints(const std::vector<Joint>& joints) {
  JointPositions out(joints.size(), 3);
  for (size_t j = 0; j < joints.size(); ++j) out.row(j) = joints[j].rest_position.transpose();
  return out;
}

class ProceduralMeasurements : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto g = ProceduralBodyGenerator::Create(SmallOptions());
    ASSERT_TRUE(g.ok()) << g.status();
    gen_ = new ProceduralBodyGenerator(std::move(*g));
  }
  static void TearDownTestSuite() {
    delete gen_;
    gen_ = nullptr;
  }
  static const Database& tmpl() { return gen_->Template(); }

  static BodyMeasurements Measure(const ProceduralSubject& s) {
    const TriMesh mesh{s.rest, tmpl().template_mesh.faces};
    auto m = MeasureMesh(mesh, tmpl().face_part, *Skeleton::Create(s.joints), RestJoints(s.joints));
    EXPECT_TRUE(m.ok()) << m.status();
    return m.value_or(BodyMeasurements{});
  }

  static ProceduralBodyGenerator* gen_;
};
ProceduralBodyGenerator* ProceduralMeasurements::gen_ = nullptr;

TEST_F(ProceduralMeasurements, TemplateSubjectIsAnAdult) {
  const BodyMeasurements m = Measure(gen_->MakeSubject(BodyShapeFactors{}));
  EXPECT_NEAR(m.height, 1.75, 0.02);
  EXPECT_GT(m.arm_span, 0.95 * m.height);  // long mitten hands: about 1.05–1.1 × height
  EXPECT_LT(m.arm_span, 1.15 * m.height);
  // The fingertips are the arm axis's extremes, so the span is both arms and the shoulders.
  EXPECT_NEAR(m.arm_span, 2 * m.arm_length + m.shoulder_width, 1e-9);
  EXPECT_GT(m.shoulder_width, 0.25);  // an adult's biacromial breadth: ~0.35–0.41 m
  EXPECT_LT(m.shoulder_width, 0.50);
  EXPECT_GT(m.leg_length, 0.42 * m.height);  // the crotch: ~0.47 of stature
  EXPECT_LT(m.leg_length, 0.50 * m.height);
  EXPECT_GT(m.chest_girth, 0.80);
  EXPECT_LT(m.chest_girth, 1.05);
  EXPECT_GT(m.waist_girth, 0.65);
  EXPECT_LT(m.waist_girth, m.chest_girth);
  EXPECT_GT(m.hip_girth, m.waist_girth);
  EXPECT_LT(m.hip_girth, 1.10);
  EXPECT_GT(m.volume, 0.055);
  EXPECT_LT(m.volume, 0.075);
}

TEST(ProceduralDatabase, MeasurementsMatchTheRecords) {
  const auto db = MakeProceduralDatabase(SmallOptions());
  ASSERT_TRUE(db.ok()) << db.status();
  // The database's meshes come without joints: regress them as a model would.
  const auto model = ScalingModel(db->template_mesh, db->face_part, db->joints);
  int checked = 0;
  for (int i : db->MeshesOf(DatabaseSet::kShape)) {
    const DatabaseMesh& mesh = db->meshes[i];
    const JointPositions joints = model->joint_regressor * mesh.vertices;
    auto m = MeasureMesh(TriMesh{mesh.vertices, db->template_mesh.faces}, db->face_part,
                         model->skeleton, joints);
    ASSERT_TRUE(m.ok()) << mesh.file << ": " << m.status();
    EXPECT_NEAR(m->height, mesh.measurements.at("height"), 1e-12) << mesh.file;
    EXPECT_NEAR(m->volume, mesh.measurements.at("volume"), 1e-12) << mesh.file;
    EXPECT_NEAR(1010.0 * m->volume, mesh.measurements.at("mass"), 1e-9) << mesh.file;
    ++checked;
  }
  EXPECT_EQ(checked, SmallOptions().shape_subjects);
}

TEST_F(ProceduralMeasurements, EachFactorMovesItsMeasurement) {
  const BodyMeasurements base = Measure(gen_->MakeSubject(BodyShapeFactors{}));
  const auto with = [&](auto set) {
    BodyShapeFactors f;
    set(&f);
    return Measure(gen_->MakeSubject(f));
  };
  const BodyMeasurements tall = with([](BodyShapeFactors* f) { f->stature = 1.1; });
  EXPECT_GT(tall.height, base.height * 1.07);  // the head grows less than the rest
  EXPECT_GT(tall.arm_span, base.arm_span * 1.05);
  EXPECT_GT(tall.leg_length, base.leg_length * 1.05);
  EXPECT_GT(tall.volume, base.volume * 1.2);

  const BodyMeasurements waist = with([](BodyShapeFactors* f) { f->waist_girth = 1.2; });
  EXPECT_GT(waist.waist_girth, base.waist_girth * 1.1);
  EXPECT_NEAR(waist.height, base.height, 0.005);
  const BodyMeasurements chest = with([](BodyShapeFactors* f) { f->chest_girth = 1.2; });
  EXPECT_GT(chest.chest_girth, base.chest_girth * 1.1);
  EXPECT_LT(chest.hip_girth, base.hip_girth * 1.02);
  const BodyMeasurements hips = with([](BodyShapeFactors* f) { f->hip_girth = 1.2; });
  EXPECT_GT(hips.hip_girth, base.hip_girth * 1.1);
  EXPECT_LT(hips.chest_girth, base.chest_girth * 1.02);
  const BodyMeasurements legs = with([](BodyShapeFactors* f) { f->leg_length = 1.1; });
  EXPECT_GT(legs.leg_length, base.leg_length * 1.07);
  EXPECT_GT(legs.height, base.height);
  const BodyMeasurements arms = with([](BodyShapeFactors* f) { f->arm_length = 1.1; });
  EXPECT_GT(arms.arm_span, base.arm_span * 1.05);
  EXPECT_NEAR(arms.height, base.height, 0.005);
}

TEST_F(ProceduralMeasurements, MeasureBodyOfAModelScalesWithItsShape) {
  const Database& t = tmpl();
  const auto model = ScalingModel(t.template_mesh, t.face_part, t.joints);
  const auto synth = Synthesizer::Create(model);
  ASSERT_TRUE(synth.ok()) << synth.status();
  // The template is a T-pose already: the canonical pose is the rest pose.
  const auto pose = CanonicalPose(**synth, Eigen::VectorXd());
  ASSERT_TRUE(pose.ok()) << pose.status();
  EXPECT_LT(pose->body_pose.cwiseAbs().maxCoeff(), 1e-3);
  const auto direct =
      MeasureMesh(t.template_mesh, t.face_part, model->skeleton, RestJoints(t.joints));
  ASSERT_TRUE(direct.ok()) << direct.status();
  const auto base = MeasureBody(**synth, Eigen::VectorXd());
  ASSERT_TRUE(base.ok()) << base.status();
  const auto big = MeasureBody(**synth, Eigen::VectorXd::Constant(1, 1.0));
  ASSERT_TRUE(big.ok()) << big.status();
  const auto b = MeasurementList(*base), d = MeasurementList(*direct), g = MeasurementList(*big);
  for (size_t i = 0; i < b.size(); ++i) {
    EXPECT_NEAR(b[i].second, d[i].second, 1e-3 * d[i].second) << b[i].first;
    const double expected = b[i].first == "volume" ? 1.1 * 1.1 * 1.1 : 1.1;
    EXPECT_NEAR(g[i].second / b[i].second, expected, 0.01) << g[i].first;
  }
}

TEST_F(ProceduralMeasurements, APoseModelIsMeasuredInTheTPose) {
  const Database& t = tmpl();
  const Skeleton skeleton = *Skeleton::Create(t.joints);
  // The template with the arms lowered by 45° and the elbows bent 30° forward becomes the model's
  // rest pose, as MakeHuman's: its elbows cannot straighten within their limits.
  BodyParams a_pose;
  a_pose.body_pose = Eigen::VectorXd::Zero(skeleton.NumPoseDofs());
  a_pose.body_pose[skeleton.DofOffset(kLeftUpperArm) + 1] = -kPi / 4;
  a_pose.body_pose[skeleton.DofOffset(kRightUpperArm) + 1] = kPi / 4;
  a_pose.body_pose[skeleton.DofOffset(kLeftForearm)] = -kPi / 6;
  a_pose.body_pose[skeleton.DofOffset(kRightForearm)] = kPi / 6;
  const ProceduralSubject base = gen_->MakeSubject(BodyShapeFactors{});
  const TriMesh a_mesh{gen_->Pose(base, a_pose), t.template_mesh.faces};
  std::vector<Joint> a_joints = t.joints;
  const SkeletonPose posed = skeleton.Pose(a_pose);
  for (size_t j = 0; j < a_joints.size(); ++j)
    a_joints[j].rest_position = posed.joint_positions.row(j).transpose();
  const auto model = ScalingModel(a_mesh, t.face_part, a_joints);
  const auto synth = Synthesizer::Create(model);
  ASSERT_TRUE(synth.ok()) << synth.status();

  const auto pose = CanonicalPose(**synth, Eigen::VectorXd());
  ASSERT_TRUE(pose.ok()) << pose.status();
  BodyMesh body;
  ASSERT_TRUE((*synth)->Synthesize(*pose, &body).ok());
  for (int s = 0; s < 2; ++s) {
    const int u = s == 0 ? kLeftUpperArm : kRightUpperArm;
    const Eigen::Vector3d arm = (body.joints.row(u + 2) - body.joints.row(u)).transpose();
    EXPECT_LT(std::abs(arm.z()), 0.01 * arm.norm()) << "arm " << s << " is not horizontal";
    EXPECT_GT(std::abs(arm.x()), 0.999 * arm.norm()) << "arm " << s << " is not sideways";
    const Eigen::Vector3d upper = (body.joints.row(u + 1) - body.joints.row(u)).transpose();
    EXPECT_GT(upper.normalized().dot(arm.normalized()), std::cos(0.05)) << "arm " << s << " bent";
    // Back up by 45°, plus the degree or two the rigid parts' stitching lets the arm sag; the
    // elbow straightened beyond its limit.
    EXPECT_NEAR(pose->body_pose[skeleton.DofOffset(u) + 1], s == 0 ? kPi / 4 : -kPi / 4, 0.04);
    EXPECT_NEAR(pose->body_pose[skeleton.DofOffset(u + 1)], s == 0 ? kPi / 6 : -kPi / 6, 0.01);
  }
  const auto m = MeasureBody(**synth, Eigen::VectorXd());
  ASSERT_TRUE(m.ok()) << m.status();
  const BodyMeasurements t_pose = Measure(base);
  // The skinned A-pose squashes the shoulders a little, which rigid parts do not undo.
  EXPECT_NEAR(m->arm_span, t_pose.arm_span, 0.03);
  EXPECT_NEAR(m->height, t_pose.height, 0.01);
  EXPECT_NEAR(m->leg_length, t_pose.leg_length, 0.01);
  EXPECT_NEAR(m->waist_girth, t_pose.waist_girth, 0.01);
  EXPECT_NEAR(m->volume, t_pose.volume, 0.02 * t_pose.volume);
  // Measured as it stands, the A-pose's span is far shorter.
  const auto raw = MeasureMesh(a_mesh, t.face_part, model->skeleton, RestJoints(a_joints));
  ASSERT_TRUE(raw.ok()) << raw.status();
  EXPECT_LT(raw->arm_span, t_pose.arm_span - 0.3) << raw->arm_span;
}

// A fitted sequence's posture-invariant shape: the body of a scaling model at β = 1 (10 % larger
// than the template) in several postures, turned and moved, comes back as one shape in the T-pose,
// measured as the body itself is in the T-pose, with little spread over the frames (the rigid
// parts' stitching at the joints, about a centimetre, is all that changes with the posture).
TEST_F(ProceduralMeasurements, PostureInvariantShapeOfASequence) {
  const Database& t = tmpl();
  const auto model = ScalingModel(t.template_mesh, t.face_part, t.joints);
  const auto synth = Synthesizer::Create(model);
  ASSERT_TRUE(synth.ok()) << synth.status();
  const Skeleton& skeleton = model->skeleton;
  std::vector<BodyParams> frames;
  for (int f = 0; f < 4; ++f) {
    BodyParams p;
    p.betas = Eigen::VectorXd::Constant(1, 1.0);
    p.body_pose = Eigen::VectorXd::Zero(skeleton.NumPoseDofs());
    // Arms lowered and raised, an elbow and a knee bent, the whole body turned and moved.
    p.body_pose[skeleton.DofOffset(kLeftUpperArm) + 1] = -0.15 * f;
    p.body_pose[skeleton.DofOffset(kRightUpperArm) + 1] = 0.12 * f;
    p.body_pose[skeleton.DofOffset(kLeftForearm)] = -0.1 * f;
    p.body_pose[skeleton.DofOffset(kRightShin)] = 0.08 * f;
    p.global_orient = Eigen::Vector3d(0, 0, 0.4 * f);
    p.transl = Eigen::Vector3d(0.1 * f, -0.05 * f, 0);
    frames.push_back(p);
  }
  SequenceShapeOptions o;
  o.max_frames = 3;
  o.reconstruct.lbfgs_iterations = 30;
  o.reconstruct.scale_sources = 8;
  const auto shape = PostureInvariantSequenceShape(**synth, frames, o);
  ASSERT_TRUE(shape.ok()) << shape.status();
  EXPECT_EQ(shape->frames, 3);
  const auto truth = MeasureBody(**synth, frames[0].betas);
  const auto mean_body = MeasureBody(**synth, Eigen::VectorXd());
  ASSERT_TRUE(truth.ok() && mean_body.ok());
  const auto got = MeasurementList(shape->measurements), want = MeasurementList(*truth),
             spread = MeasurementList(shape->spread);
  for (size_t i = 0; i < got.size(); ++i) {
    if (got[i].first == "volume") {  // cubic in the lengths: three times their relative error
      EXPECT_NEAR(got[i].second, want[i].second, 0.08 * want[i].second);
      continue;
    }
    EXPECT_NEAR(got[i].second, want[i].second, 0.015) << got[i].first;
    EXPECT_LT(spread[i].second, 0.015) << got[i].first;
  }
  EXPECT_GT(shape->measurements.height, mean_body->height + 0.1);
  EXPECT_GT(shape->variation_mm, 0);
  EXPECT_LT(shape->variation_mm, 10);
  // The shape stands in the T-pose: its arms span as wide as the body's own.
  EXPECT_NEAR(shape->measurements.arm_span, truth->arm_span, 0.015);
  // Bad input.
  EXPECT_EQ(PostureInvariantSequenceShape(**synth, {}, o).status().code(),
            absl::StatusCode::kInvalidArgument);
  o.max_frames = 0;
  EXPECT_THAT(PostureInvariantSequenceShape(**synth, frames, o).status().message(),
              HasSubstr("max_frames"));
}

// MakeHuman's template (when the data is there): an A-pose with the elbows bent 40° at the end of
// their range, measured in the T-pose.
TEST(MeasureBody, MakeHumanTemplateIsMeasuredInTheTPose) {
  const std::string dir = testing::SharedDir() + "/makehuman";
  if (!std::filesystem::exists(dir + "/3dobjs/base.obj"))
    GTEST_SKIP() << "MakeHuman data not found at " << dir;
  const auto gen = MakeHumanGenerator::Load(dir);
  ASSERT_TRUE(gen.ok()) << gen.status();
  const Database& t = gen->Template();
  const auto model = ScalingModel(t.template_mesh, t.face_part, t.joints);
  const auto synth = Synthesizer::Create(model);
  ASSERT_TRUE(synth.ok()) << synth.status();
  const auto m = MeasureBody(**synth, Eigen::VectorXd());
  ASSERT_TRUE(m.ok()) << m.status();
  const double height =
      t.template_mesh.vertices.col(2).maxCoeff() - t.template_mesh.vertices.col(2).minCoeff();
  EXPECT_NEAR(m->height, height, 0.02 * height);  // rigid parts sag a little at the shoulders
  EXPECT_GT(m->arm_span, 0.97 * m->height);       // an adult's span is about their height
  EXPECT_LT(m->arm_span, 1.05 * m->height);
  EXPECT_GT(m->leg_length, 0.44 * height);
  EXPECT_LT(m->leg_length, 0.50 * height);
  EXPECT_GT(m->chest_girth, m->waist_girth + 0.1);
  EXPECT_GT(m->hip_girth, m->waist_girth + 0.1);
  EXPECT_NEAR(m->volume, SignedVolume(t.template_mesh), 0.01 * m->volume);
}

TEST(MeasureBody, NeedsTheHumanSkeletonsJoints) {
  TubeModelOptions o;
  o.rings = 8;
  o.segments = 8;
  o.parts = 3;
  o.betas = 2;
  const auto tube = std::make_shared<const ScapeModel>(MakeTubeModel(o).value());
  const auto synth = Synthesizer::Create(tube);
  ASSERT_TRUE(synth.ok()) << synth.status();
  const auto m = MeasureBody(**synth, Eigen::VectorXd::Zero(2));
  EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(m.status().message(), HasSubstr("no joint 'pelvis'"));
}

}  // namespace
}  // namespace scape
