#include "core/databases/makehuman_rig.h"

#include <utility>

#include <Eigen/Geometry>
#include <Eigen/SparseCore>

#include "absl/strings/str_cat.h"

namespace scape::makehuman_internal {

absl::StatusOr<Rig> BindRig(SkeletonFile bones, const std::string& path) {
  Rig rig;
  rig.bones = std::move(bones);
  rig.root_bone = 0;
  // Driving bones and parts: a bone belongs to the part of its nearest driving ancestor.
  rig.bone_part.assign(rig.bones.bone_names.size(), -1);
  for (int p = 0; p < kNumHumanParts; ++p) {
    const auto it = rig.bones.bone_index.find(kDriverBones[p]);
    if (it == rig.bones.bone_index.end()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": bone '", kDriverBones[p],
                                                     "' (our joint '", HumanJoints()[p].name,
                                                     "') not found"));
    }
    rig.driver[p] = it->second;
    rig.bone_part[it->second] = p;
  }
  for (size_t b = 0; b < rig.bones.bone_names.size(); ++b) {
    if (rig.bone_part[b] >= 0) continue;
    rig.bone_part[b] =
        rig.bones.bone_parent[b] < 0 ? kPelvis : rig.bone_part[rig.bones.bone_parent[b]];
  }
  const char* const tips[2] = {"finger3-1.L", "finger3-1.R"};
  for (int s = 0; s < 2; ++s) {
    const auto it = rig.bones.bone_index.find(tips[s]);
    if (it == rig.bones.bone_index.end()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": bone '", tips[s], "' not found"));
    }
    rig.hand_tip[s] = it->second;
  }
  const char* const clavicles[2] = {"clavicle.L", "clavicle.R"};
  for (int s = 0; s < 2; ++s) {
    const auto it = rig.bones.bone_index.find(clavicles[s]);
    bool ancestor = false;
    if (it != rig.bones.bone_index.end()) {
      const int arm = rig.driver[s == 0 ? kLeftUpperArm : kRightUpperArm];
      for (int b = rig.bones.bone_parent[arm]; b >= 0; b = rig.bones.bone_parent[b])
        ancestor |= b == it->second;
    }
    if (!ancestor || rig.bone_part[it->second] != kChest) {
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": bone '", clavicles[s], "' ",
          it == rig.bones.bone_index.end() ? "not found"
                                           : "is not an ancestor of the upper arm in the chest"));
    }
    rig.clavicle[s] = it->second;
  }
  return rig;
}

MakeHumanBody RestBody(const Rig& rig, const Vertices& morphed, int num_body) {
  // Bone heads from the joint groups, then the body frame: metres, +Z up, standing on z = 0 with
  // the pelvis joint above the origin.
  const Eigen::Matrix3d a = kMetresPerUnit * BodyFromMakeHuman();
  const int nb = rig.NumBones();
  MakeHumanBody body;
  body.vertices = morphed.topRows(num_body) * a.transpose();
  body.bone_heads.resize(nb, 3);
  for (int b = 0; b < nb; ++b) {
    Eigen::RowVector3d sum = Eigen::RowVector3d::Zero();
    const std::vector<int>& group = rig.bones.joint_vertices[rig.bones.bone_head[b]];
    for (int i : group) sum += morphed.row(i);
    body.bone_heads.row(b) = (sum / static_cast<double>(group.size())) * a.transpose();
  }
  const Eigen::RowVector3d pelvis = body.bone_heads.row(rig.driver[kPelvis]);
  const Eigen::RowVector3d shift(-pelvis.x(), -pelvis.y(), -body.vertices.col(2).minCoeff());
  body.vertices.rowwise() += shift;
  body.bone_heads.rowwise() += shift;
  body.joints.resize(kNumHumanParts, 3);
  for (int p = 0; p < kNumHumanParts; ++p) body.joints.row(p) = body.bone_heads.row(rig.driver[p]);
  return body;
}

std::vector<Joint> TemplateJoints(const Rig& rig, const MakeHumanBody& body) {
  std::vector<Joint> joints = HumanJoints();
  for (int j = 0; j < kNumHumanParts; ++j) joints[j].rest_position = body.joints.row(j).transpose();
  // Arm joints: turn the T-pose arm direction (left −X, right +X) onto the rest arm's direction;
  // the elbow's z axis (flexion) then turns about the arm onto the elbow's hinge (normal to the
  // upper arm and the forearm).
  for (int s = 0; s < 2; ++s) {
    const int upper = s == 0 ? kLeftUpperArm : kRightUpperArm;
    const Eigen::Vector3d t_pose(s == 0 ? -1.0 : 1.0, 0.0, 0.0);
    const Eigen::Vector3d hand_tip = body.bone_heads.row(rig.hand_tip[s]).transpose();
    const Eigen::Vector3d ends[3] = {joints[upper + 1].rest_position,
                                     joints[upper + 2].rest_position, hand_tip};
    Eigen::Vector3d dir[3];
    for (int k = 0; k < 3; ++k) {
      dir[k] = (ends[k] - joints[upper + k].rest_position).normalized();
      joints[upper + k].frame =
          Eigen::Quaterniond::FromTwoVectors(t_pose, dir[k]).normalized().toRotationMatrix();
    }
    Eigen::Matrix3d& elbow = joints[upper + 1].frame;
    Eigen::Vector3d hinge = dir[0].cross(dir[1]);
    if (hinge.norm() > 0.1) {
      if (hinge.dot(elbow.col(2)) < 0) hinge = -hinge;
      const Eigen::Vector3d x = elbow.col(0);
      const Eigen::Vector3d z = (hinge - hinge.dot(x) * x).normalized();
      elbow.col(2) = z;
      elbow.col(1) = z.cross(x);
    }
  }
  return joints;
}

void SetPartWeights(const Rig& rig, const Faces& faces, int num_body, Database* db) {
  // Part weights: the bones' weights summed per part (rows already sum to 1).
  const int nv = num_body;
  Eigen::MatrixXd part_weight = Eigen::MatrixXd::Zero(nv, kNumHumanParts);
  for (int v = 0; v < nv; ++v) {
    for (int k = rig.weights.offset[v]; k < rig.weights.offset[v + 1]; ++k) {
      part_weight(v, rig.bone_part[rig.weights.bone[k]]) += rig.weights.weight[k];
    }
  }
  std::vector<Eigen::Triplet<double>> triplets;
  for (int v = 0; v < nv; ++v) {
    for (int p = 0; p < kNumHumanParts; ++p) {
      if (part_weight(v, p) > 0) triplets.emplace_back(v, p, part_weight(v, p));
    }
  }
  db->skin_weights.resize(nv, kNumHumanParts);
  db->skin_weights.setFromTriplets(triplets.begin(), triplets.end());
  db->skin_weights.makeCompressed();
  db->face_part.resize(faces.rows());
  for (int f = 0; f < faces.rows(); ++f) {
    Eigen::RowVectorXd sum = Eigen::RowVectorXd::Zero(kNumHumanParts);
    for (int c = 0; c < 3; ++c) sum += part_weight.row(faces(f, c));
    Eigen::Index best;
    sum.maxCoeff(&best);
    db->face_part[f] = static_cast<int>(best);
  }
}

absl::StatusOr<Vertices> SkinBody(const Rig& rig, const MakeHumanBody& body,
                                  const MakeHumanPose& pose, Vertices* joints) {
  const int nb = rig.NumBones();
  const int num_body = static_cast<int>(rig.weights.offset.size()) - 1;
  if (static_cast<int>(pose.bone_rotations.size()) != nb) {
    return absl::InvalidArgumentError(absl::StrCat("MakeHuman pose '", pose.name, "' has ",
                                                   pose.bone_rotations.size(),
                                                   " bone rotations; the skeleton has ", nb));
  }
  if (body.vertices.rows() != num_body || body.bone_heads.rows() != nb ||
      body.joints.rows() != kNumHumanParts) {
    return absl::InvalidArgumentError("MakeHuman body: sizes do not match the loaded data");
  }
  if (!pose.transl.allFinite()) {
    return absl::InvalidArgumentError(
        absl::StrCat("MakeHuman pose '", pose.name, "': transl is not finite"));
  }
  for (int b = 0; b < nb; ++b) {
    const Eigen::Matrix3d& r = pose.bone_rotations[b];
    if (!r.allFinite() || (r.transpose() * r - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
        r.determinant() < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("MakeHuman pose '", pose.name, "': bone_rotations[", b, "] (",
                       rig.bones.bone_names[b], ") is not a rotation"));
    }
  }
  // Forward kinematics in world-aligned axes: each bone rotates about its head.
  std::vector<Eigen::Matrix3d> rot(nb);
  std::vector<Eigen::Vector3d> head(nb), trans(nb);
  for (int b = 0; b < nb; ++b) {
    const int p = rig.bones.bone_parent[b];
    const Eigen::Vector3d rest = body.bone_heads.row(b).transpose();
    if (p < 0) {
      rot[b] = pose.bone_rotations[b];
      head[b] = rest;
    } else {
      rot[b] = rot[p] * pose.bone_rotations[b];
      head[b] = head[p] + rot[p] * (rest - body.bone_heads.row(p).transpose());
    }
  }
  const Eigen::Vector3d shift =
      body.joints.row(kPelvis).transpose() + pose.transl - head[rig.driver[kPelvis]];
  for (int b = 0; b < nb; ++b) {
    trans[b] = head[b] + shift - rot[b] * body.bone_heads.row(b).transpose();
  }
  if (joints != nullptr) {
    joints->resize(kNumHumanParts, 3);
    for (int p = 0; p < kNumHumanParts; ++p)
      joints->row(p) = (head[rig.driver[p]] + shift).transpose();
  }
  Vertices out(num_body, 3);
  const SkinWeights& sw = rig.weights;
  for (int v = 0; v < num_body; ++v) {
    const Eigen::Vector3d x = body.vertices.row(v).transpose();
    Eigen::Vector3d y = Eigen::Vector3d::Zero();
    for (int k = sw.offset[v]; k < sw.offset[v + 1]; ++k) {
      const int b = sw.bone[k];
      y += sw.weight[k] * (rot[b] * x + trans[b]);
    }
    out.row(v) = y.transpose();
  }
  return out;
}

}  // namespace scape::makehuman_internal
