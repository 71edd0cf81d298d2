#include "core/body/scape_model.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/geometry/mesh_ops.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

absl::Status Invalid(const std::string& what) { return absl::InvalidArgumentError(what); }

// Index of the first non-finite entry, or −1.
template <typename Derived>
Eigen::Index FirstNonFinite(const Eigen::DenseBase<Derived>& m) {
  const auto* data = m.derived().data();
  for (Eigen::Index i = 0; i < m.size(); ++i) {
    if (!std::isfinite(data[i])) return i;
  }
  return -1;
}

absl::Status ValidateControls(const ShapeControlMaps& c, int nj, Eigen::Index k) {
  const Eigen::Index nc = static_cast<Eigen::Index>(c.names.size());
  const auto bad = [](const std::string& what) { return Invalid("controls." + what); };
  if (c.names != ShapeControlNames())
    return bad("names: not the controls this build knows, in its order (" +
               absl::StrJoin(ShapeControlNames(), ", ") + ")");
  if (c.mean.size() != nc || c.stddev.size() != nc)
    return bad(absl::StrCat("mean, stddev: need ", nc, " values each (one per name)"));
  for (Eigen::Index i = 0; i < nc; ++i) {
    if (!std::isfinite(c.mean[i]) || !(c.stddev[i] > 0) || !std::isfinite(c.stddev[i]))
      return bad(absl::StrCat("'", c.names[i], "': mean not finite or stddev not positive"));
  }
  if (c.correlation.rows() != nc || c.correlation.cols() != nc || !c.correlation.allFinite())
    return bad(absl::StrCat("correlation: need a finite ", nc, " by ", nc, " matrix"));
  if (static_cast<int>(c.part_inputs.size()) != nj || static_cast<int>(c.part_map.size()) != nj)
    return bad(absl::StrCat("parts: need one per part (", nj, ")"));
  for (int j = 0; j < nj; ++j) {
    const std::vector<int>& in = c.part_inputs[j];
    for (size_t i = 0; i < in.size(); ++i) {
      if (in[i] < 0 || in[i] >= nc || (i > 0 && in[i] <= in[i - 1]))
        return bad(
            absl::StrCat("parts[", j, "].inputs: not increasing control indices in [0, ", nc, ")"));
    }
    if (c.part_map[j].rows() != k ||
        c.part_map[j].cols() != 1 + static_cast<Eigen::Index>(in.size()) ||
        !c.part_map[j].allFinite())
      return bad(
          absl::StrCat("parts[", j, "].map: need a finite ", k, " by ", 1 + in.size(), " matrix"));
  }
  if (c.unrestricted_map.rows() != k || c.unrestricted_map.cols() != 1 + nc ||
      !c.unrestricted_map.allFinite())
    return bad(absl::StrCat("unrestricted_map: need a finite ", k, " by ", 1 + nc, " matrix"));
  if (c.measure_map.rows() != nc || c.measure_map.cols() != 1 + k || !c.measure_map.allFinite())
    return bad(absl::StrCat("measure_map: need a finite ", nc, " by ", 1 + k, " matrix"));
  return absl::OkStatus();
}

}  // namespace

absl::Status ScapeModel::Validate() const {
  if (units != "m")
    return Invalid(absl::StrCat("units: '", units, "' is not supported (only \"m\")"));
  if (!up.allFinite() || std::abs(up.norm() - 1.0) > 1e-6)
    return Invalid("up: must be a unit vector");

  const int nv = NumVertices();
  const int nf = NumFaces();
  if (nv < 3) return Invalid(absl::StrCat("template_mesh: ", nv, " vertices (need at least 3)"));
  if (nf < 1) return Invalid("template_mesh: no faces");
  if (Eigen::Index i = FirstNonFinite(template_mesh.vertices); i >= 0) {
    return Invalid(absl::StrCat("template_mesh: vertex ", i / 3, " is not finite"));
  }
  std::vector<char> used(nv, 0);
  for (int f = 0; f < nf; ++f) {
    for (int c = 0; c < 3; ++c) {
      const int v = template_mesh.faces(f, c);
      if (v < 0 || v >= nv) {
        return Invalid(absl::StrCat("template_mesh: face ", f, " vertex index ", v,
                                    " out of range [0, ", nv, ")"));
      }
      used[v] = 1;
    }
    if (template_mesh.faces(f, 0) == template_mesh.faces(f, 1) ||
        template_mesh.faces(f, 1) == template_mesh.faces(f, 2) ||
        template_mesh.faces(f, 0) == template_mesh.faces(f, 2)) {
      return Invalid(absl::StrCat("template_mesh: face ", f, " repeats a vertex"));
    }
  }
  for (int v = 0; v < nv; ++v) {
    if (!used[v]) return Invalid(absl::StrCat("template_mesh: vertex ", v, " is used by no face"));
  }
  if (const Components comps = ConnectedComponents(template_mesh.faces, nv); comps.count != 1) {
    return Invalid(absl::StrCat("template_mesh: ", comps.count, " connected parts (must be one)"));
  }

  const int nj = skeleton.NumJoints();
  if (nj == 0) return Invalid("skeleton: no joints");
  if (static_cast<int>(face_part.size()) != nf) {
    return Invalid(absl::StrCat("face_part: ", face_part.size(), " entries for ", nf, " faces"));
  }
  for (int f = 0; f < nf; ++f) {
    if (face_part[f] < 0 || face_part[f] >= nj) {
      return Invalid(
          absl::StrCat("face_part[", f, "] = ", face_part[f], " out of range [0, ", nj, ")"));
    }
  }

  if (static_cast<int>(pose_joint_offsets.size()) != nf + 1) {
    return Invalid(absl::StrCat("pose_joint_offsets: ", pose_joint_offsets.size(),
                                " entries (need #F + 1 = ", nf + 1, ")"));
  }
  if (pose_joint_offsets[0] != 0) return Invalid("pose_joint_offsets[0] must be 0");
  for (int f = 0; f < nf; ++f) {
    if (pose_joint_offsets[f + 1] < pose_joint_offsets[f]) {
      return Invalid(absl::StrCat("pose_joint_offsets[", f + 1, "] decreases"));
    }
    if (pose_joint_offsets[f + 1] - pose_joint_offsets[f] > kMaxPoseJointsPerFace) {
      return Invalid(absl::StrCat("pose_joint_offsets: face ", f, " depends on more than ",
                                  kMaxPoseJointsPerFace, " joints"));
    }
  }
  if (static_cast<size_t>(pose_joint_offsets.back()) != pose_joints.size()) {
    return Invalid(absl::StrCat("pose_joints: ", pose_joints.size(), " entries, offsets say ",
                                pose_joint_offsets.back()));
  }
  std::vector<std::vector<int>> adjacent(nj);
  for (int p = 0; p < nj; ++p) adjacent[p] = skeleton.AdjacentJoints(p);
  for (int f = 0; f < nf; ++f) {
    const auto& adj = adjacent[face_part[f]];
    for (int i = pose_joint_offsets[f]; i < pose_joint_offsets[f + 1]; ++i) {
      const int j = pose_joints[i];
      if (std::find(adj.begin(), adj.end(), j) == adj.end()) {
        return Invalid(absl::StrCat("pose_joints: face ", f, " (part ", face_part[f],
                                    ") depends on joint ", j,
                                    ", which is not adjacent to its part"));
      }
    }
  }
  const size_t expected_coeffs = NumPoseCoeffs();
  if (pose_coeffs.size() != expected_coeffs) {
    return Invalid(
        absl::StrCat("pose_coeffs: ", pose_coeffs.size(), " values (need ", expected_coeffs, ")"));
  }
  for (size_t i = 0; i < pose_coeffs.size(); ++i) {
    if (!std::isfinite(pose_coeffs[i]))
      return Invalid(absl::StrCat("pose_coeffs[", i, "] is not finite"));
  }

  const Eigen::Index nd = 9 * static_cast<Eigen::Index>(nf);
  if (shape_mean.size() != nd) {
    return Invalid(
        absl::StrCat("shape_mean: ", shape_mean.size(), " values (need 9·#F = ", nd, ")"));
  }
  if (Eigen::Index i = FirstNonFinite(shape_mean); i >= 0) {
    return Invalid(absl::StrCat("shape_mean[", i, "] is not finite"));
  }
  const Eigen::Index k = shape_stddev.size();
  if (shape_basis.rows() != nd || shape_basis.cols() != k) {
    return Invalid(absl::StrCat("shape_basis: ", shape_basis.rows(), " by ", shape_basis.cols(),
                                " (need ", nd, " by ", k, ")"));
  }
  if (Eigen::Index i = FirstNonFinite(shape_basis); i >= 0) {
    return Invalid(
        absl::StrCat("shape_basis: entry ", i % nd, " of component ", i / nd, " is not finite"));
  }
  for (Eigen::Index c = 0; c < k; ++c) {
    if (!(shape_stddev[c] > 0) || !std::isfinite(shape_stddev[c])) {
      return Invalid(absl::StrCat("shape_stddev[", c, "] = ", shape_stddev[c],
                                  " (must be positive and finite)"));
    }
    if (std::abs(shape_basis.col(c).norm() - 1.0) > 1e-6) {
      return Invalid(absl::StrCat("shape_basis: component ", c, " is not unit length"));
    }
  }

  if (joint_regressor.rows() != nj || joint_regressor.cols() != nv) {
    return Invalid(absl::StrCat("joint_regressor: ", joint_regressor.rows(), " by ",
                                joint_regressor.cols(), " (need #J by #V = ", nj, " by ", nv, ")"));
  }
  for (int j = 0; j < nj; ++j) {
    double sum = 0;
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(joint_regressor, j); it;
         ++it) {
      if (!std::isfinite(it.value())) {
        return Invalid(absl::StrCat("joint_regressor: joint ", j, " weight of vertex ", it.col(),
                                    " is not finite"));
      }
      sum += it.value();
    }
    if (std::abs(sum - 1.0) > 1e-6) {
      return Invalid(absl::StrCat("joint_regressor: weights of joint ", j, " '",
                                  skeleton.joint(j).name, "' sum to ", sum, " (must be 1)"));
    }
  }
  if (!controls.empty()) SCAPE_RETURN_IF_ERROR(ValidateControls(controls, nj, k));
  return absl::OkStatus();
}

void SetIdentityPoseRegressors(ScapeModel* model, int joints_per_face) {
  const int nf = model->NumFaces();
  model->pose_joint_offsets.assign(nf + 1, 0);
  model->pose_joints.clear();
  for (int f = 0; f < nf; ++f) {
    const std::vector<int> adj = model->skeleton.AdjacentJoints(model->face_part[f]);
    const int n = std::min<int>(joints_per_face, static_cast<int>(adj.size()));
    model->pose_joints.insert(model->pose_joints.end(), adj.begin(), adj.begin() + n);
    model->pose_joint_offsets[f + 1] = static_cast<int>(model->pose_joints.size());
  }
  model->pose_coeffs.assign(model->NumPoseCoeffs(), 0.0);
  for (int f = 0; f < nf; ++f) {
    const size_t base = model->PoseCoeffOffset(f);
    const int cols = model->NumPoseFeatures(f);
    // Constant column of rows (0,0), (1,1), (2,2) of Q.
    for (int d = 0; d < 3; ++d) model->pose_coeffs[base + static_cast<size_t>(4 * d) * cols] = 1.0;
  }
}

Eigen::VectorXd AffineWeights(const Vertices& template_vertices, const std::vector<int>& vertices,
                              const Eigen::Vector3d& target) {
  const int n = static_cast<int>(vertices.size());
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (int v : vertices) centroid += template_vertices.row(v).transpose();
  centroid /= n;
  // Rows: centred coordinates and the affine constraint; the minimum-norm solution of A·w = b.
  Eigen::MatrixXd a(4, n);
  for (int i = 0; i < n; ++i) {
    a.block<3, 1>(0, i) = template_vertices.row(vertices[i]).transpose() - centroid;
    a(3, i) = 1.0;
  }
  Eigen::Vector4d b;
  b << target - centroid, 1.0;
  return a.completeOrthogonalDecomposition().solve(b);
}

absl::Status BuildJointRegressor(ScapeModel* model) {
  const int nj = model->skeleton.NumJoints();
  const Faces& faces = model->template_mesh.faces;
  std::vector<std::vector<int>> part_vertices(nj);
  for (int f = 0; f < model->NumFaces(); ++f) {
    for (int c = 0; c < 3; ++c) part_vertices[model->face_part[f]].push_back(faces(f, c));
  }
  for (auto& pv : part_vertices) {
    std::sort(pv.begin(), pv.end());
    pv.erase(std::unique(pv.begin(), pv.end()), pv.end());
  }
  std::vector<Eigen::Triplet<double>> triplets;
  for (int j = 0; j < nj; ++j) {
    const Eigen::Vector3d joint = model->skeleton.joint(j).rest_position;
    std::vector<int> support;
    if (j == 0) {
      support = part_vertices[0];
    } else {
      // Vertices of the two parts the joint connects, within 1.5× the seam's mean radius of the
      // joint: a 3D cloud around the joint, so that the affine weights reproduce it exactly.
      const int parent = model->skeleton.joint(j).parent;
      std::vector<int> seam;
      std::set_intersection(part_vertices[j].begin(), part_vertices[j].end(),
                            part_vertices[parent].begin(), part_vertices[parent].end(),
                            std::back_inserter(seam));
      if (seam.empty()) {
        return absl::InvalidArgumentError(
            absl::StrCat("joint '", model->skeleton.joint(j).name,
                         "': its part shares no vertex with its parent's"));
      }
      double radius = 0;
      for (int v : seam)
        radius += (model->template_mesh.vertices.row(v).transpose() - joint).norm();
      radius = 1.5 * radius / static_cast<double>(seam.size());
      for (int part : {j, parent}) {
        for (int v : part_vertices[part]) {
          if ((model->template_mesh.vertices.row(v).transpose() - joint).norm() <= radius)
            support.push_back(v);
        }
      }
      std::sort(support.begin(), support.end());
      support.erase(std::unique(support.begin(), support.end()), support.end());
    }
    if (support.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("joint '", model->skeleton.joint(j).name, "': no vertices"));
    }
    const Eigen::VectorXd w = AffineWeights(model->template_mesh.vertices, support, joint);
    for (size_t i = 0; i < support.size(); ++i)
      triplets.emplace_back(j, support[i], w[static_cast<Eigen::Index>(i)]);
  }
  model->joint_regressor.resize(nj, model->NumVertices());
  model->joint_regressor.setFromTriplets(triplets.begin(), triplets.end());
  return absl::OkStatus();
}

}  // namespace scape
