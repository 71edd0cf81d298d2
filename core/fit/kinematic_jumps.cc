#include "core/fit/kinematic_jumps.h"

#include <cmath>

#include <Eigen/Geometry>

#include "core/body/rotation.h"

namespace scape {

namespace {

BodySide SideOf(const SkeletonAnatomy& anatomy, int joint) {
  return joint < static_cast<int>(anatomy.sides.size()) ? anatomy.sides[joint] : BodySide::kMidline;
}

int MirrorOf(const SkeletonAnatomy& anatomy, int joint) {
  return joint < static_cast<int>(anatomy.mirrors.size()) ? anatomy.mirrors[joint] : -1;
}

}  // namespace

std::vector<std::vector<int>> LimbChains(const Skeleton& skeleton, const SkeletonAnatomy& anatomy) {
  std::vector<std::vector<int>> chains;
  std::vector<int> chain_of(skeleton.NumJoints(), -1);
  for (int j = 1; j < skeleton.NumJoints(); ++j) {
    if (SideOf(anatomy, j) == BodySide::kMidline) continue;
    const int parent = skeleton.joint(j).parent;
    if (parent >= 0 && chain_of[parent] >= 0) {
      chain_of[j] = chain_of[parent];
    } else {
      chain_of[j] = static_cast<int>(chains.size());
      chains.emplace_back();
    }
    chains[chain_of[j]].push_back(j);
  }
  return chains;
}

LimbSymmetry FindLimbSymmetry(const Skeleton& skeleton, const SkeletonAnatomy& anatomy,
                              const Eigen::Vector3d& up) {
  LimbSymmetry out;
  const int nj = skeleton.NumJoints();
  out.chains = LimbChains(skeleton, anatomy);
  std::vector<int> chain_of(nj, -1);
  for (size_t c = 0; c < out.chains.size(); ++c)
    for (const int j : out.chains[c]) chain_of[j] = static_cast<int>(c);
  out.mirror_dof.assign(skeleton.NumPoseDofs(), -1);
  out.mirror_sign.assign(skeleton.NumPoseDofs(), 0.0);

  // The lateral axis: from the right joints to the left ones, across the up axis.
  const Eigen::Vector3d u = up.normalized();
  Eigen::Vector3d lateral = Eigen::Vector3d::Zero();
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  int paired = 0;
  for (int j = 1; j < nj; ++j) {
    if (SideOf(anatomy, j) != BodySide::kLeft) continue;
    const int r = MirrorOf(anatomy, j);
    if (r < 0) continue;
    lateral += skeleton.joint(j).rest_position - skeleton.joint(r).rest_position;
    centre += skeleton.joint(j).rest_position + skeleton.joint(r).rest_position;
    ++paired;
  }
  lateral -= u * u.dot(lateral);
  if (paired == 0 || lateral.norm() < 1e-6) return out;
  const Eigen::Vector3d n = lateral.normalized();
  centre /= 2.0 * paired;
  const Eigen::Matrix3d m = Eigen::Matrix3d::Identity() - 2.0 * n * n.transpose();

  for (size_t a = 0; a < out.chains.size(); ++a) {
    const std::vector<int>& left = out.chains[a];
    if (SideOf(anatomy, left[0]) != BodySide::kLeft) continue;
    const int right_root = MirrorOf(anatomy, left[0]);
    if (right_root < 0 || chain_of[right_root] < 0) continue;
    const int b = chain_of[right_root];
    const std::vector<int>& right = out.chains[b];
    if (right.size() != left.size() || right[0] != right_root) continue;
    // Joint by joint (each the mirror of the other), DOF by DOF.
    std::vector<std::pair<int, double>> map;  // for each left DOF: right DOF, sign
    bool mirrors = true;
    for (size_t i = 0; i < left.size() && mirrors; ++i) {
      const Joint& jl = skeleton.joint(left[i]);
      const int ri = MirrorOf(anatomy, left[i]);
      if (ri != right[i]) {
        mirrors = false;
        break;
      }
      const Joint& jr = skeleton.joint(ri);
      const Eigen::Vector3d pl = m * (jl.rest_position - centre) + centre;
      if ((pl - jr.rest_position).norm() > 0.02 || jl.dofs.size() != jr.dofs.size()) {
        mirrors = false;
        break;
      }
      for (size_t k = 0; k < jl.dofs.size(); ++k) {
        const Eigen::Vector3d al = m * jl.frame.col(jl.dofs[k].axis);
        const double s = jr.frame.col(jr.dofs[k].axis).dot(al);
        if (std::abs(std::abs(s) - 1.0) > 1e-3) {
          mirrors = false;
          break;
        }
        map.emplace_back(skeleton.DofOffset(ri) + static_cast<int>(k), s > 0 ? -1.0 : 1.0);
      }
    }
    if (!mirrors) continue;
    size_t next = 0;
    for (const int j : left) {
      for (size_t k = 0; k < skeleton.joint(j).dofs.size(); ++k, ++next) {
        const int dl = skeleton.DofOffset(j) + static_cast<int>(k);
        const auto [dr, sign] = map[next];
        out.mirror_dof[dl] = dr;
        out.mirror_dof[dr] = dl;
        out.mirror_sign[dl] = sign;
        out.mirror_sign[dr] = sign;
      }
    }
    out.mirror_pairs.emplace_back(static_cast<int>(a), b);
  }
  return out;
}

Eigen::VectorXd SwapLimbs(const Skeleton& skeleton, const LimbSymmetry& symmetry,
                          const Eigen::VectorXd& body_pose, const std::vector<int>& pairs) {
  Eigen::VectorXd out = body_pose;
  for (const int p : pairs) {
    const auto [a, b] = symmetry.mirror_pairs[p];
    for (const int chain : {a, b})
      for (const int j : symmetry.chains[chain])
        for (size_t k = 0; k < skeleton.joint(j).dofs.size(); ++k) {
          const int d = skeleton.DofOffset(j) + static_cast<int>(k);
          out[symmetry.mirror_dof[d]] = symmetry.mirror_sign[d] * body_pose[d];
        }
  }
  skeleton.ClampToLimits(&out);
  return out;
}

std::vector<BodyParams> LimbSwapJumps(const Skeleton& skeleton, const LimbSymmetry& symmetry,
                                      const BodyParams& body) {
  std::vector<BodyParams> out;
  const int n = static_cast<int>(symmetry.mirror_pairs.size());
  if (n == 0 || n > 8 || body.body_pose.size() != skeleton.NumPoseDofs()) return out;
  for (unsigned mask = 1; mask < (1u << n); ++mask) {
    std::vector<int> pairs;
    for (int p = 0; p < n; ++p)
      if (mask & (1u << p)) pairs.push_back(p);
    BodyParams jump = body;
    jump.body_pose = SwapLimbs(skeleton, symmetry, body.body_pose, pairs);
    out.push_back(std::move(jump));
  }
  return out;
}

std::optional<BodyParams> RootTwistJump(const Skeleton& skeleton, const Eigen::Vector3d& up,
                                        const BodyParams& body) {
  if (body.body_pose.size() != skeleton.NumPoseDofs()) return std::nullopt;
  const Eigen::Vector3d u = up.normalized();
  std::vector<std::pair<int, double>> twists;  // body_pose entry, sign of its axis against up
  for (const int c : skeleton.Children(0)) {
    const Joint& j = skeleton.joint(c);
    for (size_t k = 0; k < j.dofs.size(); ++k) {
      const double s = j.frame.col(j.dofs[k].axis).dot(u);
      if (std::abs(s) > 0.99) twists.emplace_back(skeleton.DofOffset(c) + static_cast<int>(k), s);
    }
  }
  if (twists.empty()) return std::nullopt;
  double delta = 0;
  for (const auto& [d, s] : twists) delta += s * body.body_pose[d];
  delta /= static_cast<double>(twists.size());
  if (std::abs(delta) < 0.05) return std::nullopt;
  const SkeletonPose before = skeleton.Pose(body);
  BodyParams out = body;
  out.global_orient =
      MatrixToAxisAngle(AxisAngleToMatrix(delta * u) * AxisAngleToMatrix(body.global_orient));
  const Eigen::Matrix3d root = AxisAngleToMatrix(out.global_orient);
  // Each child keeps its world rotation, then one with a single joint below it (a thigh) turns,
  // by the least rotation, to point at where that joint (the knee) was: the root's turn moved the
  // child's own joint (the hip) around the root.
  const auto set_world = [&](int c, const Eigen::Matrix3d& world) {
    out.body_pose.segment(skeleton.DofOffset(c), skeleton.joint(c).dofs.size()) =
        skeleton.AnglesFor(c, root.transpose() * world);
  };
  for (const int c : skeleton.Children(0)) set_world(c, before.world_rotations[c]);
  const SkeletonPose kept = skeleton.Pose(out);
  for (const int c : skeleton.Children(0)) {
    if (skeleton.Children(c).size() != 1) continue;
    const int g = skeleton.Children(c)[0];
    const Eigen::Vector3d now = kept.joint_positions.row(g) - kept.joint_positions.row(c);
    const Eigen::Vector3d was = before.joint_positions.row(g) - kept.joint_positions.row(c);
    if (now.norm() < 1e-9 || was.norm() < 1e-9) continue;
    set_world(c, Eigen::Quaterniond::FromTwoVectors(now, was).toRotationMatrix() *
                     before.world_rotations[c]);
  }
  skeleton.ClampToLimits(&out.body_pose);
  return out;
}

std::vector<BodyParams> HeadingTurns(const Eigen::Vector3d& up, const BodyParams& body,
                                     const std::vector<double>& angles) {
  std::vector<BodyParams> out;
  const Eigen::Vector3d u = up.normalized();
  for (const double angle : angles) {
    BodyParams turned = body;
    turned.global_orient =
        MatrixToAxisAngle(AxisAngleToMatrix(angle * u) * AxisAngleToMatrix(body.global_orient));
    out.push_back(std::move(turned));
  }
  return out;
}

std::vector<BodyParams> KinematicJumps(const Skeleton& skeleton, const LimbSymmetry& symmetry,
                                       const Eigen::Vector3d& up, const BodyParams& body) {
  std::vector<BodyParams> out;
  const std::optional<BodyParams> untwisted = RootTwistJump(skeleton, up, body);
  if (untwisted) out.push_back(*untwisted);
  const BodyParams& base = untwisted ? *untwisted : body;
  for (BodyParams& swap : LimbSwapJumps(skeleton, symmetry, base)) out.push_back(std::move(swap));
  return out;
}

}  // namespace scape
