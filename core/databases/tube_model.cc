#include "core/databases/tube_model.h"

#include <cmath>
#include <numbers>
#include <random>

#include <Eigen/Dense>

#include "absl/strings/str_cat.h"
#include "core/geometry/mesh_ops.h"
#include "core/util/status_macros.h"

namespace scape {

absl::Status TubeModelOptions::Validate() const {
  if (rings < 3) return absl::InvalidArgumentError("TubeModelOptions.rings must be >= 3");
  if (segments < 3) return absl::InvalidArgumentError("TubeModelOptions.segments must be >= 3");
  if (parts < 1 || parts > rings)
    return absl::InvalidArgumentError("TubeModelOptions.parts must be in [1, rings]");
  if (!(length > 0))
    return absl::InvalidArgumentError("TubeModelOptions.length must be > 0 (metres)");
  if (!(radius > 0))
    return absl::InvalidArgumentError("TubeModelOptions.radius must be > 0 (metres)");
  if (betas < 0) return absl::InvalidArgumentError("TubeModelOptions.betas must be >= 0");
  if (joints_per_face < 0 || joints_per_face > 2) {
    return absl::InvalidArgumentError("TubeModelOptions.joints_per_face must be 0, 1 or 2");
  }
  if (!std::isfinite(pose_amplitude))
    return absl::InvalidArgumentError("TubeModelOptions.pose_amplitude must be finite");
  return absl::OkStatus();
}

absl::StatusOr<ScapeModel> MakeTubeModel(const TubeModelOptions& o) {
  SCAPE_RETURN_IF_ERROR(o.Validate());
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> normal;
  ScapeModel model;
  model.metadata["source"] = "tube";
  model.metadata["description"] = absl::StrCat("tube model, ", o.rings, " rings x ", o.segments,
                                               " segments, ", o.parts, " parts, seed ", o.seed);

  // Mesh: rings between two poles; a rounded profile so the ends close smoothly.
  const int nv = o.rings * o.segments + 2;
  TriMesh& mesh = model.template_mesh;
  mesh.vertices.resize(nv, 3);
  const int bottom = o.rings * o.segments, top = bottom + 1;
  for (int i = 0; i < o.rings; ++i) {
    const double t = (i + 1.0) / (o.rings + 1.0);  // (0, 1)
    const double z = o.length * t;
    const double u = 2 * t - 1;
    const double r = o.radius * std::pow(1 - std::pow(std::abs(u), 4), 0.25);
    for (int s = 0; s < o.segments; ++s) {
      const double phi =
          2 * std::numbers::pi * s / o.segments + (i % 2) * std::numbers::pi / o.segments;
      mesh.vertices.row(i * o.segments + s) << r * std::cos(phi), r * std::sin(phi), z;
    }
  }
  mesh.vertices.row(bottom) << 0, 0, 0;
  mesh.vertices.row(top) << 0, 0, o.length;
  std::vector<Eigen::Vector3i> faces;
  auto id = [&](int i, int s) { return i * o.segments + (s % o.segments); };
  for (int i = 0; i + 1 < o.rings; ++i) {
    for (int s = 0; s < o.segments; ++s) {
      // Odd rings are rotated half a segment: split each quad along its shorter diagonal.
      if (i % 2 == 0) {
        faces.emplace_back(id(i, s), id(i, s + 1), id(i + 1, s));
        faces.emplace_back(id(i, s + 1), id(i + 1, s + 1), id(i + 1, s));
      } else {
        faces.emplace_back(id(i, s), id(i, s + 1), id(i + 1, s + 1));
        faces.emplace_back(id(i, s), id(i + 1, s + 1), id(i + 1, s));
      }
    }
  }
  for (int s = 0; s < o.segments; ++s) {
    faces.emplace_back(bottom, id(0, s + 1), id(0, s));
    faces.emplace_back(top, id(o.rings - 1, s), id(o.rings - 1, s + 1));
  }
  mesh.faces.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (size_t f = 0; f < faces.size(); ++f) mesh.faces.row(f) = faces[f];
  if (SignedVolume(mesh) < 0) mesh.faces.col(1).swap(mesh.faces.col(2));

  // Skeleton: a chain along +Z; every joint bends about all three axes.
  std::vector<Joint> joints(o.parts);
  for (int j = 0; j < o.parts; ++j) {
    joints[j].name = j == 0 ? "root" : absl::StrCat("joint", j);
    joints[j].parent = j - 1;
    joints[j].rest_position = Eigen::Vector3d(0, 0, o.length * j / o.parts);
    if (j > 0) joints[j].dofs = {{0, -1.5, 1.5}, {1, -1.5, 1.5}, {2, -1.5, 1.5}};
  }
  SCAPE_ASSIGN_OR_RETURN(model.skeleton, Skeleton::Create(std::move(joints)));

  const int nf = mesh.NumFaces();
  std::vector<Eigen::Vector3d> centroid(nf);
  model.face_part.resize(nf);
  for (int f = 0; f < nf; ++f) {
    centroid[f] = (mesh.vertices.row(mesh.faces(f, 0)) + mesh.vertices.row(mesh.faces(f, 1)) +
                   mesh.vertices.row(mesh.faces(f, 2)))
                      .transpose() /
                  3.0;
    model.face_part[f] = std::clamp(
        static_cast<int>(std::floor(centroid[f].z() / o.length * o.parts)), 0, o.parts - 1);
  }

  // Pose regressors, linear in each joint's F = R − I (ScapeModel's features): the Jacobian of a
  // linear-blend-skinning map around the joint, y = x + w(x)·F·(x − J), so that triangles near a
  // joint turn part of the way with the neighbouring part and their edges stay compatible
  // (Q = I + w·F + (F·(x − J))·∇wᵀ on the parent side; in the child's frame, where the parent turns
  // by Rᵀ, Q = I + (1 − w)·Fᵀ − (Fᵀ·(x − J))·∇wᵀ), plus a random symmetric bulge (flesh swelling
  // and flattening with flexion) near the joint, linear in the rotation vector's first-order part
  // ½·crossᵀ·vec(F) (= sin θ · axis).
  const double falloff = o.length / o.parts * 0.35;
  std::vector<Eigen::Matrix<double, 9, 3>> bulge(o.parts);
  for (auto& b : bulge) {
    for (int c = 0; c < 3; ++c) {
      Eigen::Matrix3d m;
      for (int i = 0; i < 9; ++i) m(i / 3, i % 3) = normal(rng);
      m = 0.5 * (m + m.transpose()) * (o.pose_amplitude / 3.0);
      for (int i = 0; i < 9; ++i) b(i, c) = m(i / 3, i % 3);
    }
  }
  Eigen::Matrix<double, 9, 3> cross;  // vec([r]×) = cross · r
  cross.setZero();
  cross(1, 2) = -1;  // (0,1) = −r_z
  cross(2, 1) = 1;   // (0,2) = r_y
  cross(3, 2) = 1;   // (1,0) = r_z
  cross(5, 0) = -1;  // (1,2) = −r_x
  cross(6, 1) = -1;  // (2,0) = −r_y
  cross(7, 0) = 1;   // (2,1) = r_x
  model.pose_joint_offsets.assign(nf + 1, 0);
  for (int f = 0; f < nf; ++f) {
    std::vector<int> adj = model.skeleton.AdjacentJoints(model.face_part[f]);
    std::sort(adj.begin(), adj.end(), [&](int a, int b) {
      return (centroid[f] - model.skeleton.joint(a).rest_position).norm() <
             (centroid[f] - model.skeleton.joint(b).rest_position).norm();
    });
    adj.resize(std::min<size_t>(adj.size(), o.joints_per_face));
    model.pose_joints.insert(model.pose_joints.end(), adj.begin(), adj.end());
    model.pose_joint_offsets[f + 1] = static_cast<int>(model.pose_joints.size());
  }
  model.pose_coeffs.assign(model.NumPoseCoeffs(), 0.0);
  constexpr int kF = kPoseFeaturesPerJoint;
  for (int f = 0; f < nf; ++f) {
    const size_t base = model.PoseCoeffOffset(f);
    const int cols = model.NumPoseFeatures(f);
    // Coefficient of feature F(fr, fc) of pose joint i in entry (qr, qc) of Q.
    const auto coeff = [&](int qr, int qc, int i, int fr, int fc) -> double& {
      return model
          .pose_coeffs[base + static_cast<size_t>(3 * qr + qc) * cols + 1 + kF * i + 3 * fr + fc];
    };
    for (int d = 0; d < 3; ++d) model.pose_coeffs[base + static_cast<size_t>(4 * d) * cols] = 1.0;
    for (int i = 0; i < model.NumPoseJoints(f); ++i) {
      const int j = model.pose_joints[model.pose_joint_offsets[f] + i];
      const double dz = centroid[f].z() - model.skeleton.joint(j).rest_position.z();
      // Child side weight: 0 well below the joint, ½ at it, 1 well above (smoothstep over
      // ±falloff).
      const double x = std::clamp(0.5 + 0.5 * dz / falloff, 0.0, 1.0);
      const double w_child = x * x * (3 - 2 * x);
      const double dw_dz = (x > 0 && x < 1) ? 6 * x * (1 - x) * 0.5 / falloff : 0.0;
      const bool child_side = j == model.face_part[f];
      const double near = std::exp(-(dz * dz) / (falloff * falloff));
      // ∇w = (0, 0, dw/dz): the gradient term touches only column 2 of Q.
      const Eigen::Vector3d a = centroid[f] - model.skeleton.joint(j).rest_position;
      for (int qr = 0; qr < 3; ++qr) {
        for (int qc = 0; qc < 3; ++qc) {
          if (child_side) {
            coeff(qr, qc, i, qc, qr) += 1 - w_child;
          } else {
            coeff(qr, qc, i, qr, qc) += w_child;
          }
        }
        for (int d = 0; d < 3; ++d) {
          if (child_side) {
            coeff(qr, 2, i, d, qr) -= a[d] * dw_dz;
          } else {
            coeff(qr, 2, i, qr, d) += a[d] * dw_dz;
          }
        }
      }
      const Eigen::Matrix<double, 9, 9> bulge_of_f = near * bulge[j] * 0.5 * cross.transpose();
      for (int r = 0; r < 9; ++r)
        for (int c = 0; c < 9; ++c) coeff(r / 3, r % 3, i, c / 3, c % 3) += bulge_of_f(r, c);
    }
  }

  // Shape: mean identity; components are smooth fields of radial, axial and twisting scale along
  // the tube with decreasing amplitude, orthonormalized.
  model.shape_mean.resize(9 * nf);
  for (int f = 0; f < nf; ++f) {
    Eigen::Map<Eigen::Matrix<double, 9, 1>>(model.shape_mean.data() + 9 * f) << 1, 0, 0, 0, 1, 0, 0,
        0, 1;
  }
  Eigen::MatrixXd raw(9 * static_cast<Eigen::Index>(nf), o.betas);
  for (int b = 0; b < o.betas; ++b) {
    const double freq = 0.5 + 0.5 * b,
                 phase = 2 * std::numbers::pi * std::uniform_real_distribution<>()(rng);
    const double ar = normal(rng), az = normal(rng), ax = 0.3 * normal(rng);
    for (int f = 0; f < nf; ++f) {
      const double z = centroid[f].z() / o.length;
      const double phi = std::atan2(centroid[f].y(), centroid[f].x());
      const double g =
          std::sin(std::numbers::pi * freq * z + phase) * (1 + 0.3 * std::cos(phi * (b % 3)));
      Eigen::Vector3d radial(std::cos(phi), std::sin(phi), 0);
      Eigen::Matrix3d d = ar * g *
                          (Eigen::Matrix3d::Identity() -
                           Eigen::Vector3d::UnitZ() * Eigen::Vector3d::UnitZ().transpose());
      d(2, 2) += az * g;
      d += ax * g * (radial * Eigen::Vector3d::UnitZ().transpose());
      for (int i = 0; i < 9; ++i) raw(9 * f + i, b) = d(i / 3, i % 3);
    }
  }
  // Orthonormal basis with a spectrum falling like 0.08 / (1 + b) per unit of β.
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(raw);
  model.shape_basis = qr.householderQ() * Eigen::MatrixXd::Identity(raw.rows(), o.betas);
  model.shape_stddev.resize(o.betas);
  const double scale = std::sqrt(static_cast<double>(nf));
  for (int b = 0; b < o.betas; ++b) model.shape_stddev[b] = 0.08 * scale / (1.0 + b);

  SCAPE_RETURN_IF_ERROR(BuildJointRegressor(&model));
  SCAPE_RETURN_IF_ERROR(model.Validate());
  return model;
}

}  // namespace scape
