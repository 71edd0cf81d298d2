#include "core/databases/makehuman.h"

#include <chrono>
#include <filesystem>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_replace.h"
#include "core/body/human_skeleton.h"
#include "core/databases/makehuman_files.h"
#include "core/databases/makehuman_poses.h"
#include "core/databases/makehuman_rig.h"
#include "core/databases/makehuman_subjects.h"
#include "core/geometry/mesh_ops.h"
#include "core/util/log.h"
#include "core/util/status_macros.h"

namespace scape {
namespace makehuman_internal {

// Everything MakeHumanGenerator::Load read and built.
struct Data {
  Faces faces;  // the body's triangles
  int num_body = 0;
  Rig rig;
  std::unique_ptr<SubjectMorpher> subjects;
  std::vector<MakeHumanPose> bvh_poses;
  Database template_db;
  Skeleton skeleton;
  MakeHumanBody template_body;
};

}  // namespace makehuman_internal

namespace {

namespace fs = std::filesystem;
using makehuman_internal::Data;

constexpr double kBodyDensity = 1000.0;  // kg/m³, for "mass"

}  // namespace

absl::Status MakeHumanOptions::Validate() const {
  if (data_dir.empty()) return absl::InvalidArgumentError("MakeHumanOptions.data_dir is empty");
  if (pose_count < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("MakeHumanOptions.pose_count = ", pose_count, ", must be >= 1"));
  }
  if (shape_subjects < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("MakeHumanOptions.shape_subjects = ", shape_subjects, ", must be >= 1"));
  }
  return absl::OkStatus();
}

MakeHumanGenerator::MakeHumanGenerator(std::unique_ptr<Data> data) : data_(std::move(data)) {}
MakeHumanGenerator::MakeHumanGenerator(MakeHumanGenerator&&) noexcept = default;
MakeHumanGenerator& MakeHumanGenerator::operator=(MakeHumanGenerator&&) noexcept = default;
MakeHumanGenerator::~MakeHumanGenerator() = default;

const Database& MakeHumanGenerator::Template() const { return data_->template_db; }
const Skeleton& MakeHumanGenerator::TemplateSkeleton() const { return data_->skeleton; }
const MakeHumanBody& MakeHumanGenerator::TemplateBody() const { return data_->template_body; }
int MakeHumanGenerator::NumBones() const { return data_->rig.NumBones(); }
const std::string& MakeHumanGenerator::BoneName(int b) const {
  return data_->rig.bones.bone_names[b];
}
int MakeHumanGenerator::BoneParent(int b) const { return data_->rig.bones.bone_parent[b]; }
int MakeHumanGenerator::BonePart(int b) const { return data_->rig.bone_part[b]; }
const std::vector<MakeHumanPose>& MakeHumanGenerator::BvhPoses() const { return data_->bvh_poses; }

std::vector<std::string> MakeHumanGenerator::ModifierNames() const {
  std::vector<std::string> names;
  for (const makehuman_internal::ModifierDef& m : data_->subjects->modifiers().list) {
    names.push_back(m.name);
  }
  return names;
}

absl::StatusOr<MakeHumanGenerator> MakeHumanGenerator::Load(const std::string& data_dir) {
  namespace mh = makehuman_internal;
  const auto t0 = std::chrono::steady_clock::now();
  auto d = std::make_unique<Data>();
  std::error_code ec;
  if (!fs::is_directory(data_dir, ec)) {
    return absl::NotFoundError(absl::StrCat(data_dir, ": MakeHuman data folder not found"));
  }
  SCAPE_ASSIGN_OR_RETURN(mh::BaseMesh base,
                         mh::ReadBaseMesh(absl::StrCat(data_dir, "/3dobjs/base.obj")));
  const int num_vertices = static_cast<int>(base.vertices.rows());
  d->faces = std::move(base.faces);
  d->num_body = base.num_body;
  const std::string skeleton_path = absl::StrCat(data_dir, "/rigs/default.mhskel");
  SCAPE_ASSIGN_OR_RETURN(mh::SkeletonFile bones, mh::ReadSkeletonFile(skeleton_path, num_vertices));
  SCAPE_ASSIGN_OR_RETURN(d->rig, mh::BindRig(std::move(bones), skeleton_path));
  SCAPE_ASSIGN_OR_RETURN(d->rig.weights,
                         mh::ReadSkinWeights(absl::StrCat(data_dir, "/rigs/default_weights.mhw"),
                                             d->rig.bones.bone_index, d->num_body, num_vertices));
  SCAPE_ASSIGN_OR_RETURN(mh::Modifiers modifiers, mh::ReadModifiers(data_dir));
  d->subjects = std::make_unique<mh::SubjectMorpher>(data_dir, std::move(base.vertices),
                                                     d->num_body, std::move(modifiers));
  SCAPE_ASSIGN_OR_RETURN(d->bvh_poses, mh::ReadPoseFolder(data_dir, d->rig));

  // The template: the neutral subject.
  MakeHumanGenerator gen(std::move(d));
  Data& data = *gen.data_;
  SCAPE_ASSIGN_OR_RETURN(data.template_body, gen.MakeBody(NeutralSubject()));
  const std::vector<Joint> joints = mh::TemplateJoints(data.rig, data.template_body);
  SCAPE_ASSIGN_OR_RETURN(data.skeleton, Skeleton::Create(joints));

  Database& db = data.template_db;
  db.name = "makehuman";
  db.source = absl::StrCat("MakeHuman (CC0) data at ", data_dir,
                           ": hm08 base mesh, macro/measure/limb targets, default rig, ",
                           data.bvh_poses.size(), " BVH poses");
  db.template_mesh.vertices = data.template_body.vertices;
  db.template_mesh.faces = data.faces;
  db.joints = joints;
  mh::SetPartWeights(data.rig, data.faces, data.num_body, &db);
  CoreLog().info(
      "makehuman: loaded {} ({} vertices, {} bones, {} modifiers, {} BVH poses) in {:.2f} s",
      data_dir, data.num_body, data.rig.NumBones(), data.subjects->modifiers().list.size(),
      data.bvh_poses.size(),
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  return gen;
}

absl::StatusOr<MakeHumanBody> MakeHumanGenerator::MakeBody(const Subject& subject) const {
  SCAPE_ASSIGN_OR_RETURN(const Vertices morphed, data_->subjects->Morph(subject));
  return makehuman_internal::RestBody(data_->rig, morphed, data_->num_body);
}

MakeHumanSubject MakeHumanGenerator::SampleSubject(std::mt19937_64& rng) const {
  return data_->subjects->Sample(rng);
}

std::map<std::string, double> MakeHumanGenerator::Measure(const Body& body) const {
  if (body.vertices.rows() != data_->num_body) return {};
  const TriMesh mesh{body.vertices, data_->faces};
  const double volume = SignedVolume(mesh);
  return {{"height", body.vertices.col(2).maxCoeff() - body.vertices.col(2).minCoeff()},
          {"volume", volume},
          {"mass", volume * kBodyDensity}};
}

absl::StatusOr<MakeHumanPose> MakeHumanGenerator::PoseFromParams(const BodyParams& params) const {
  return makehuman_internal::PoseFromParams(data_->rig, data_->skeleton, params);
}

MakeHumanPose MakeHumanGenerator::SamplePose(std::mt19937_64& rng) const {
  BodyParams params;
  params.body_pose = makehuman_internal::SampleBodyPose(data_->skeleton, rng);
  MakeHumanPose pose = PoseFromParams(params).value();  // valid by construction
  pose.name = "sampled";
  return pose;
}

absl::StatusOr<Vertices> MakeHumanGenerator::PoseBody(const Body& body, const Pose& pose,
                                                      Vertices* joints) const {
  return makehuman_internal::SkinBody(data_->rig, body, pose, joints);
}

absl::StatusOr<Database> MakeMakeHumanDatabase(const MakeHumanOptions& options) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  const auto t0 = std::chrono::steady_clock::now();
  SCAPE_ASSIGN_OR_RETURN(const MakeHumanGenerator gen, MakeHumanGenerator::Load(options.data_dir));
  Database db = gen.Template();
  const MakeHumanBody& tmpl = gen.TemplateBody();
  const std::map<std::string, double> tmpl_measure = gen.Measure(tmpl);
  const int num_dofs = gen.TemplateSkeleton().NumPoseDofs();

  // Separate streams, so that the pose count does not change the subjects.
  std::mt19937_64 pose_rng(options.seed);
  std::mt19937_64 shape_rng(options.seed ^ 0x9e3779b97f4a7c15ULL);
  const std::vector<MakeHumanPose>& bvh = gen.BvhPoses();
  for (int i = 0; i < options.pose_count; ++i) {
    MakeHumanPose pose;
    if (i < static_cast<int>(bvh.size())) {
      pose = bvh[i];
    } else {
      pose = gen.SamplePose(pose_rng);
      pose.name = absl::StrFormat("sampled/%03d", i - static_cast<int>(bvh.size()));
    }
    DatabaseMesh mesh;
    mesh.file = absl::StrCat("pose/", absl::StrReplaceAll(pose.name, {{"/", "_"}}), ".ply");
    mesh.subject = "mh_template";
    mesh.pose = pose.name;
    mesh.set = DatabaseSet::kPose;
    SCAPE_ASSIGN_OR_RETURN(mesh.vertices, gen.PoseBody(tmpl, pose));
    // Stand the posed body on the floor (z = 0).
    const double floor = mesh.vertices.col(2).minCoeff();
    mesh.vertices.col(2).array() -= floor;
    if (pose.params.has_value()) pose.params->transl.z() -= floor;
    mesh.params = pose.params;
    mesh.measurements = tmpl_measure;
    db.meshes.push_back(std::move(mesh));
  }
  for (int i = 0; i < options.shape_subjects; ++i) {
    const MakeHumanSubject subject = gen.SampleSubject(shape_rng);
    SCAPE_ASSIGN_OR_RETURN(const MakeHumanBody body, gen.MakeBody(subject));
    DatabaseMesh mesh;
    mesh.subject = absl::StrFormat("mh_%03d", i);
    mesh.file = absl::StrCat("shape/", mesh.subject, ".ply");
    mesh.pose = "rest";
    mesh.set = DatabaseSet::kShape;
    mesh.vertices = body.vertices;
    BodyParams params;
    params.body_pose = Eigen::VectorXd::Zero(num_dofs);
    params.transl = (body.joints.row(kPelvis) - tmpl.joints.row(kPelvis)).transpose();
    mesh.params = params;
    mesh.measurements = gen.Measure(body);
    db.meshes.push_back(std::move(mesh));
  }
  CoreLog().info("makehuman: database of {} poses and {} subjects in {:.2f} s", options.pose_count,
                 options.shape_subjects,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  return db;
}

}  // namespace scape
