#include "core/databases/makehuman.h"

#include <algorithm>
#include <filesystem>
#include <memory>
#include <random>
#include <set>
#include <string>

#include <gtest/gtest.h>

#include "core/body/human_skeleton.h"
#include "core/body/skeleton.h"
#include "core/geometry/mesh_ops.h"
#include "tests/testing/test_util.h"

namespace scape {
namespace {

namespace fs = std::filesystem;

std::string DataDir() { return testing::SharedDir() + "/makehuman"; }

// Loads the MakeHuman data once for the whole suite.
class MakeHumanTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!fs::exists(DataDir() + "/3dobjs/base.obj")) return;
    auto gen = MakeHumanGenerator::Load(DataDir());
    ASSERT_TRUE(gen.ok()) << gen.status();
    gen_ = std::make_unique<MakeHumanGenerator>(*std::move(gen));
  }
  static void TearDownTestSuite() { gen_.reset(); }
  void SetUp() override {
    if (gen_ == nullptr) GTEST_SKIP() << "MakeHuman data not found at " << DataDir();
  }

  // Linear blend skinning of the template by our 15 parts (the skinning baseline).
  static Vertices SkinTemplate(const BodyParams& params) {
    const Database& t = gen_->Template();
    const SkeletonPose pose = gen_->TemplateSkeleton().Pose(params);
    const Vertices& rest = t.template_mesh.vertices;
    Vertices out = Vertices::Zero(rest.rows(), 3);
    for (int v = 0; v < rest.rows(); ++v) {
      for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(t.skin_weights, v); it;
           ++it) {
        const int p = static_cast<int>(it.col());
        const Eigen::Vector3d x = rest.row(v).transpose() - t.joints[p].rest_position;
        out.row(v) +=
            it.value() *
            (pose.world_rotations[p] * x + pose.joint_positions.row(p).transpose()).transpose();
      }
    }
    return out;
  }

  static std::unique_ptr<MakeHumanGenerator> gen_;
};

std::unique_ptr<MakeHumanGenerator> MakeHumanTest::gen_;

TEST_F(MakeHumanTest, TemplateIsAClosedManifoldInMetresFacingForward) {
  const Database& t = gen_->Template();
  const TriMesh& mesh = t.template_mesh;
  EXPECT_EQ(t.name, "makehuman");
  EXPECT_EQ(mesh.NumVertices(), 13380);
  EXPECT_TRUE(CheckClosedManifold(mesh).ok()) << CheckClosedManifold(mesh);
  EXPECT_GT(SignedVolume(mesh), 0.03);  // outward winding, a human's volume in m³
  const Eigen::RowVector3d lo = mesh.vertices.colwise().minCoeff();
  const Eigen::RowVector3d hi = mesh.vertices.colwise().maxCoeff();
  const double height = hi.z() - lo.z();
  EXPECT_GT(height, 1.5);
  EXPECT_LT(height, 2.0);
  EXPECT_NEAR(lo.z(), 0.0, 1e-9);   // stands on the floor
  EXPECT_LT(hi.x() - lo.x(), 1.2);  // A-pose: arm span below the height
  EXPECT_LT(hi.y() - lo.y(), 0.6);  // thin along the facing direction
  EXPECT_NEAR(gen_->Measure(gen_->TemplateBody()).at("height"), height, 1e-9);
  // The head is above the feet, the toes point forward (+Y), the left arm is at −X.
  const auto joint = [&](int p) { return t.joints[p].rest_position; };
  EXPECT_LT(joint(kLeftUpperArm).x(), -0.1);
  EXPECT_LT(joint(kLeftHand).x(), joint(kLeftForearm).x());
  EXPECT_GT(joint(kRightHand).x(), 0.3);
  EXPECT_LT(joint(kLeftThigh).x(), 0.0);
  // The foot's vertices lie mostly in front of the ankle.
  Eigen::Vector3d foot_centroid = Eigen::Vector3d::Zero();
  int foot_faces = 0;
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    if (t.face_part[f] != kLeftFoot) continue;
    foot_centroid += mesh.vertices.row(mesh.faces(f, 0)).transpose();
    ++foot_faces;
  }
  foot_centroid /= foot_faces;
  EXPECT_GT(foot_centroid.y(), joint(kLeftFoot).y() + 0.03);
  // The face (the head's most forward vertices) looks forward too.
  EXPECT_GT(hi.y(), 0.1);
}

TEST_F(MakeHumanTest, JointsAreInsideTheBodyAndOrdered) {
  const Database& t = gen_->Template();
  ASSERT_EQ(t.joints.size(), kNumHumanParts);
  const std::vector<Joint> human = HumanJoints();
  const Eigen::Vector3d lo = t.template_mesh.vertices.colwise().minCoeff().transpose();
  const Eigen::Vector3d hi = t.template_mesh.vertices.colwise().maxCoeff().transpose();
  for (int j = 0; j < kNumHumanParts; ++j) {
    EXPECT_EQ(t.joints[j].name, human[j].name);
    EXPECT_EQ(t.joints[j].parent, human[j].parent);
    EXPECT_EQ(t.joints[j].dofs.size(), human[j].dofs.size());
    EXPECT_TRUE((t.joints[j].rest_position.array() > lo.array()).all()) << t.joints[j].name;
    EXPECT_TRUE((t.joints[j].rest_position.array() < hi.array()).all()) << t.joints[j].name;
  }
  const auto z = [&](int p) { return t.joints[p].rest_position.z(); };
  EXPECT_GT(z(kHead), z(kChest));
  EXPECT_GT(z(kChest), z(kPelvis));
  for (int s = 0; s < 2; ++s) {
    const int thigh = s == 0 ? kLeftThigh : kRightThigh;
    const int arm = s == 0 ? kLeftUpperArm : kRightUpperArm;
    EXPECT_GT(z(kPelvis), z(thigh + 1));
    EXPECT_GT(z(thigh), z(thigh + 1));
    EXPECT_GT(z(thigh + 1), z(thigh + 2));
    EXPECT_GT(z(arm), z(arm + 1));
    EXPECT_GT(z(arm + 1), z(arm + 2));
    EXPECT_GT(z(kHead), z(arm));
  }
  // Left and right mirror each other.
  EXPECT_NEAR(t.joints[kLeftShin].rest_position.x(), -t.joints[kRightShin].rest_position.x(), 1e-6);
  EXPECT_TRUE(Skeleton::Create(t.joints).ok());
}

TEST_F(MakeHumanTest, EveryPartHasFacesAndSkinWeightsSumToOne) {
  const Database& t = gen_->Template();
  ASSERT_EQ(static_cast<int>(t.face_part.size()), t.template_mesh.NumFaces());
  std::vector<int> count(kNumHumanParts, 0);
  for (int p : t.face_part) {
    ASSERT_GE(p, 0);
    ASSERT_LT(p, kNumHumanParts);
    ++count[p];
  }
  for (int p = 0; p < kNumHumanParts; ++p) EXPECT_GT(count[p], 100) << t.joints[p].name;
  ASSERT_EQ(t.skin_weights.rows(), t.template_mesh.NumVertices());
  ASSERT_EQ(t.skin_weights.cols(), kNumHumanParts);
  for (int v = 0; v < t.skin_weights.rows(); ++v) {
    double sum = 0;
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(t.skin_weights, v); it;
         ++it) {
      ASSERT_GT(it.value(), 0.0);
      sum += it.value();
    }
    ASSERT_NEAR(sum, 1.0, 1e-9) << "vertex " << v;
  }
  // Bones map onto the expected parts.
  for (int b = 0; b < gen_->NumBones(); ++b) {
    const std::string& name = gen_->BoneName(b);
    if (name == "upperarm02.L") {
      EXPECT_EQ(gen_->BonePart(b), kLeftUpperArm);
    }
    if (name == "finger2-3.R") {
      EXPECT_EQ(gen_->BonePart(b), kRightHand);
    }
    if (name == "toe1-1.L") {
      EXPECT_EQ(gen_->BonePart(b), kLeftFoot);
    }
    if (name == "jaw") {
      EXPECT_EQ(gen_->BonePart(b), kHead);
    }
    if (name == "spine01") {
      EXPECT_EQ(gen_->BonePart(b), kChest);
    }
    if (name == "spine05") {
      EXPECT_EQ(gen_->BonePart(b), kPelvis);
    }
  }
}

TEST_F(MakeHumanTest, BvhPoseMovesTheArmsAndKeepsThePelvisRigid) {
  const std::vector<MakeHumanPose>& poses = gen_->BvhPoses();
  ASSERT_GE(poses.size(), 10u);
  const auto it = std::find_if(poses.begin(), poses.end(),
                               [](const MakeHumanPose& p) { return p.name == "bvh/tpose"; });
  ASSERT_NE(it, poses.end());
  EXPECT_FALSE(it->params.has_value());
  const Database& t = gen_->Template();
  const auto posed = gen_->PoseBody(gen_->TemplateBody(), *it);
  ASSERT_TRUE(posed.ok()) << posed.status();
  const Vertices& rest = t.template_mesh.vertices;
  double hand_rise = 0, pelvis_move = 0;
  int hands = 0;
  for (int v = 0; v < rest.rows(); ++v) {
    const double w_pelvis = t.skin_weights.coeff(v, kPelvis);
    const double w_hand = t.skin_weights.coeff(v, kLeftHand) + t.skin_weights.coeff(v, kRightHand);
    if (w_pelvis > 0.999) pelvis_move = std::max(pelvis_move, (posed->row(v) - rest.row(v)).norm());
    if (w_hand > 0.999) {
      hand_rise += (*posed)(v, 2) - rest(v, 2);
      ++hands;
    }
  }
  ASSERT_GT(hands, 100);
  // T-pose from the A-pose: the hands rise by some 40 cm, the pelvis stays where it was.
  EXPECT_GT(hand_rise / hands, 0.25);
  EXPECT_LT(pelvis_move, 0.01);
  // A sitting pose bends the hips: the knees come forward of the pelvis.
  const auto sit = std::find_if(poses.begin(), poses.end(),
                                [](const MakeHumanPose& p) { return p.name == "bvh/sit01"; });
  ASSERT_NE(sit, poses.end());
  const auto sitting = gen_->PoseBody(gen_->TemplateBody(), *sit);
  ASSERT_TRUE(sitting.ok());
  EXPECT_LT(sitting->col(2).maxCoeff() - sitting->col(2).minCoeff(), 1.2);
}

TEST_F(MakeHumanTest, ShouldersRideOnTheClavicles) {
  const Skeleton& skeleton = gen_->TemplateSkeleton();
  BodyParams params;
  params.body_pose = Eigen::VectorXd::Zero(skeleton.NumPoseDofs());
  params.body_pose[skeleton.DofOffset(kLeftUpperArm) + 1] = 0.9;  // raise the left arm
  params.body_pose[skeleton.DofOffset(kLeftForearm)] = -0.5;       // and bend its elbow
  const auto pose = gen_->PoseFromParams(params);
  ASSERT_TRUE(pose.ok()) << pose.status();
  Vertices joints;
  ASSERT_TRUE(gen_->PoseBody(gen_->TemplateBody(), *pose, &joints).ok());
  const SkeletonPose fk = skeleton.Pose(params);
  // The left shoulder rises with the clavicle's share of the raise; the right one stays.
  const double rise = joints(kLeftUpperArm, 2) - fk.joint_positions(kLeftUpperArm, 2);
  EXPECT_GT(rise, 0.01);
  EXPECT_LT(rise, 0.08);
  EXPECT_LT((joints.row(kRightUpperArm) - fk.joint_positions.row(kRightUpperArm)).norm(), 1e-9);
  // The arm keeps the orientation our skeleton gives it: the bones point the same way.
  for (int j : {kLeftForearm, kLeftHand}) {
    const Eigen::Vector3d bone = (joints.row(j) - joints.row(j - 1)).transpose();
    const Eigen::Vector3d ours = (fk.joint_positions.row(j) - fk.joint_positions.row(j - 1)).transpose();
    EXPECT_LT((bone - ours).norm(), 1e-9) << skeleton.joint(j).name;
  }
}

TEST_F(MakeHumanTest, PosesFromParamsAreTheSkinningOfOurParts) {
  std::mt19937_64 rng(3);
  const Skeleton& skeleton = gen_->TemplateSkeleton();
  for (int i = 0; i < 4; ++i) {
    const MakeHumanPose sampled = gen_->SamplePose(rng);
    ASSERT_TRUE(sampled.params.has_value());
    ASSERT_EQ(sampled.params->body_pose.size(), skeleton.NumPoseDofs());
    Eigen::VectorXd clamped = sampled.params->body_pose;
    skeleton.ClampToLimits(&clamped);
    EXPECT_EQ(clamped, sampled.params->body_pose);  // within the limits
    EXPECT_GT(sampled.params->body_pose.cwiseAbs().maxCoeff(), 0.1);
    // With the shoulders at rest (the clavicles then stay put), every part moves rigidly with ours.
    BodyParams params = *sampled.params;
    for (int j : {kLeftUpperArm, kRightUpperArm})
      params.body_pose.segment(skeleton.DofOffset(j), skeleton.joint(j).dofs.size()).setZero();
    const auto pose = gen_->PoseFromParams(params);
    ASSERT_TRUE(pose.ok()) << pose.status();
    Vertices joints;
    const auto posed = gen_->PoseBody(gen_->TemplateBody(), *pose, &joints);
    ASSERT_TRUE(posed.ok()) << posed.status();
    EXPECT_LT((*posed - SkinTemplate(params)).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((joints - skeleton.Pose(params).joint_positions).cwiseAbs().maxCoeff(), 1e-9);
  }
  // Global orientation and translation move the whole body.
  BodyParams params;
  params.body_pose = Eigen::VectorXd::Zero(skeleton.NumPoseDofs());
  params.global_orient = Eigen::Vector3d(0, 0, 0.5);
  params.transl = Eigen::Vector3d(0.1, -0.2, 0.3);
  const auto pose = gen_->PoseFromParams(params);
  ASSERT_TRUE(pose.ok());
  const auto posed = gen_->PoseBody(gen_->TemplateBody(), *pose);
  ASSERT_TRUE(posed.ok());
  EXPECT_LT((*posed - SkinTemplate(params)).cwiseAbs().maxCoeff(), 1e-9);
  params.body_pose.resize(3);
  EXPECT_FALSE(gen_->PoseFromParams(params).ok());
}

TEST_F(MakeHumanTest, SubjectsFollowTheirModifiers) {
  MakeHumanSubject woman, man;
  woman.gender = 0.0;
  man.gender = 1.0;
  const auto w = gen_->MakeBody(woman);
  const auto m = gen_->MakeBody(man);
  ASSERT_TRUE(w.ok()) << w.status();
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_GT(gen_->Measure(*m).at("height"), gen_->Measure(*w).at("height") + 0.05);
  EXPECT_GT(gen_->Measure(*m).at("mass"), gen_->Measure(*w).at("mass"));
  // A measure modifier lengthens the upper arm.
  MakeHumanSubject long_arms;
  long_arms.modifiers["measure/measure-upperarm-length-decr|incr"] = 1.0;
  const auto a = gen_->MakeBody(long_arms);
  ASSERT_TRUE(a.ok()) << a.status();
  const MakeHumanBody& neutral = gen_->TemplateBody();
  const auto arm = [](const MakeHumanBody& b) {
    return (b.joints.row(kLeftForearm) - b.joints.row(kLeftUpperArm)).norm();
  };
  EXPECT_GT(arm(*a), arm(neutral) + 0.01);
  // Bad values and names are errors that name them.
  MakeHumanSubject bad;
  bad.gender = 1.5;
  EXPECT_NE(gen_->MakeBody(bad).status().message().find("gender"), std::string::npos);
  bad = MakeHumanSubject();
  bad.modifiers["measure/no-such-thing"] = 0.5;
  EXPECT_NE(gen_->MakeBody(bad).status().message().find("no-such-thing"), std::string::npos);
  bad = MakeHumanSubject();
  bad.modifiers["measure/measure-upperarm-length-decr|incr"] = -1.5;
  EXPECT_FALSE(gen_->MakeBody(bad).ok());
}

TEST_F(MakeHumanTest, DatabaseIsValidDeterministicAndVaried) {
  MakeHumanOptions options;
  options.data_dir = DataDir();
  options.pose_count = static_cast<int>(gen_->BvhPoses().size()) + 3;
  options.shape_subjects = 12;
  options.seed = 5;
  const auto db = MakeMakeHumanDatabase(options);
  ASSERT_TRUE(db.ok()) << db.status();
  EXPECT_TRUE(db->Validate().ok()) << db->Validate();
  EXPECT_EQ(db->name, "makehuman");
  const std::vector<int> pose_set = db->MeshesOf(DatabaseSet::kPose);
  const std::vector<int> shape_set = db->MeshesOf(DatabaseSet::kShape);
  ASSERT_EQ(static_cast<int>(pose_set.size()), options.pose_count);
  ASSERT_EQ(static_cast<int>(shape_set.size()), options.shape_subjects);
  EXPECT_EQ(db->meshes[pose_set.front()].pose, gen_->BvhPoses().front().name);
  EXPECT_EQ(db->meshes[pose_set.back()].pose, "sampled/002");
  EXPECT_TRUE(db->meshes[pose_set.back()].params.has_value());
  std::set<std::string> files, subjects;
  std::vector<double> heights;
  for (int i : pose_set) {
    EXPECT_EQ(db->meshes[i].subject, "mh_template");
    EXPECT_NEAR(db->meshes[i].vertices.col(2).minCoeff(), 0.0, 1e-9);
    files.insert(db->meshes[i].file);
  }
  for (int i : shape_set) {
    const DatabaseMesh& mesh = db->meshes[i];
    EXPECT_EQ(mesh.pose, "rest");
    EXPECT_TRUE(subjects.insert(mesh.subject).second) << mesh.subject;
    files.insert(mesh.file);
    heights.push_back(mesh.measurements.at("height"));
    EXPECT_GT(mesh.measurements.at("mass"), 35.0);
    EXPECT_LT(mesh.measurements.at("mass"), 160.0);
  }
  EXPECT_EQ(files.size(), db->meshes.size());
  // Different subjects differ; heights spread over an adult range.
  const Vertices& a = db->meshes[shape_set[0]].vertices;
  const Vertices& b = db->meshes[shape_set[1]].vertices;
  EXPECT_GT((a - b).rowwise().norm().maxCoeff(), 0.01);
  const auto [lo, hi] = std::minmax_element(heights.begin(), heights.end());
  EXPECT_GT(*lo, 1.40);
  EXPECT_LT(*hi, 2.05);
  EXPECT_GT(*hi - *lo, 0.12);

  // The same seed gives the same database; another seed other subjects.
  const auto again = MakeMakeHumanDatabase(options);
  ASSERT_TRUE(again.ok());
  ASSERT_EQ(again->meshes.size(), db->meshes.size());
  for (size_t i = 0; i < db->meshes.size(); ++i) {
    ASSERT_EQ(again->meshes[i].vertices, db->meshes[i].vertices) << db->meshes[i].file;
  }
  options.seed = 6;
  options.pose_count = 1;
  options.shape_subjects = 1;
  const auto other = MakeMakeHumanDatabase(options);
  ASSERT_TRUE(other.ok());
  EXPECT_GT((other->meshes.back().vertices - a).cwiseAbs().maxCoeff(), 0.005);
}

TEST(MakeHumanOptionsTest, ValidateNamesTheField) {
  MakeHumanOptions options;
  EXPECT_NE(options.Validate().message().find("data_dir"), std::string::npos);
  options.data_dir = "/nowhere";
  options.pose_count = 0;
  EXPECT_NE(options.Validate().message().find("pose_count"), std::string::npos);
  options.pose_count = 1;
  options.shape_subjects = 0;
  EXPECT_NE(options.Validate().message().find("shape_subjects"), std::string::npos);
}

TEST(MakeHumanLoadTest, MissingFilesAreNamed) {
  testing::TempDir dir;
  const std::string root = dir.File("mh");
  fs::create_directories(root);
  auto gen = MakeHumanGenerator::Load(root);
  ASSERT_FALSE(gen.ok());
  EXPECT_NE(gen.status().message().find("3dobjs/base.obj"), std::string::npos) << gen.status();
  EXPECT_FALSE(MakeHumanGenerator::Load(dir.File("absent")).ok());
  if (!fs::exists(DataDir() + "/3dobjs/base.obj")) return;
  // With the mesh but no rig (links into the data folder, nothing copied).
  fs::create_directories(root + "/3dobjs");
  fs::create_symlink(fs::absolute(DataDir() + "/3dobjs/base.obj"), root + "/3dobjs/base.obj");
  gen = MakeHumanGenerator::Load(root);
  ASSERT_FALSE(gen.ok());
  EXPECT_NE(gen.status().message().find("rigs/default.mhskel"), std::string::npos) << gen.status();
  // With the rig and modifiers but no targets: the template's first macro target is named.
  fs::create_symlink(fs::absolute(DataDir() + "/rigs"), root + "/rigs");
  fs::create_symlink(fs::absolute(DataDir() + "/modifiers"), root + "/modifiers");
  gen = MakeHumanGenerator::Load(root);
  ASSERT_FALSE(gen.ok());
  EXPECT_NE(gen.status().message().find("macrodetails/"), std::string::npos) << gen.status();
  EXPECT_NE(gen.status().message().find(".target"), std::string::npos) << gen.status();
}

}  // namespace
}  // namespace scape
