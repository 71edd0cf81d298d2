#include "proto/model_io.h"

#include <cerrno>
#include <cstring>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "core/util/file_io.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

template <typename T, typename Repeated>
void Append(Repeated* out, const T* data, size_t n) {
  out->Reserve(static_cast<int>(out->size() + n));
  for (size_t i = 0; i < n; ++i) out->Add(data[i]);
}

absl::Status SizeError(const std::string& field, int64_t got, int64_t want) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", got, " values (need ", want, ")"));
}

template <typename Repeated>
void AppendRowMajor(Repeated* out, const Eigen::MatrixXd& m) {
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> r = m;
  Append(out, r.data(), r.size());
}

// A rows × cols matrix from row-major values; SizeError names `field` when the count differs.
template <typename Repeated>
absl::StatusOr<Eigen::MatrixXd> RowMajor(const Repeated& values, int64_t rows, int64_t cols,
                                         const std::string& field) {
  if (values.size() != rows * cols) return SizeError(field, values.size(), rows * cols);
  return Eigen::MatrixXd(
      Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          values.data(), rows, cols));
}

}  // namespace

scape::v1::ScapeModelFile ModelToProto(const ScapeModel& model) {
  scape::v1::ScapeModelFile file;
  file.set_magic("scape-model");
  file.set_format_version(kModelFormatVersion);
  file.set_units(model.units);
  Append(file.mutable_up(), model.up.data(), 3);
  Append(file.mutable_template_mesh()->mutable_vertices(), model.template_mesh.vertices.data(),
         model.template_mesh.vertices.size());
  Append(file.mutable_template_mesh()->mutable_faces(), model.template_mesh.faces.data(),
         model.template_mesh.faces.size());
  Append(file.mutable_face_part(), model.face_part.data(), model.face_part.size());
  for (const Joint& j : model.skeleton.joints()) {
    scape::v1::Joint* pj = file.add_joints();
    pj->set_name(j.name);
    pj->set_parent(j.parent);
    Append(pj->mutable_rest_position(), j.rest_position.data(), 3);
    if (!j.frame.isIdentity(0.0)) {
      const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> f = j.frame;
      Append(pj->mutable_frame(), f.data(), 9);
    }
    for (const JointDof& d : j.dofs) {
      scape::v1::JointDof* pd = pj->add_dofs();
      pd->set_axis(static_cast<uint32_t>(d.axis));
      pd->set_min_angle(d.min_angle);
      pd->set_max_angle(d.max_angle);
    }
  }
  Append(file.mutable_pose()->mutable_joint_offsets(), model.pose_joint_offsets.data(),
         model.pose_joint_offsets.size());
  Append(file.mutable_pose()->mutable_joints(), model.pose_joints.data(), model.pose_joints.size());
  Append(file.mutable_pose()->mutable_coeffs(), model.pose_coeffs.data(), model.pose_coeffs.size());
  Append(file.mutable_shape()->mutable_mean(), model.shape_mean.data(), model.shape_mean.size());
  Append(file.mutable_shape()->mutable_basis(), model.shape_basis.data(), model.shape_basis.size());
  Append(file.mutable_shape()->mutable_stddev(), model.shape_stddev.data(),
         model.shape_stddev.size());
  for (int j = 0; j < model.joint_regressor.outerSize(); ++j) {
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(model.joint_regressor, j);
         it; ++it) {
      file.mutable_joint_regressor()->add_joint(j);
      file.mutable_joint_regressor()->add_vertex(static_cast<int>(it.col()));
      file.mutable_joint_regressor()->add_weight(it.value());
    }
  }
  for (const auto& [k, v] : model.metadata) (*file.mutable_metadata())[k] = v;
  if (const ShapeControlMaps& c = model.controls; !c.empty()) {
    scape::v1::ShapeControls* pc = file.mutable_controls();
    for (const std::string& n : c.names) pc->add_names(n);
    Append(pc->mutable_mean(), c.mean.data(), c.mean.size());
    Append(pc->mutable_stddev(), c.stddev.data(), c.stddev.size());
    AppendRowMajor(pc->mutable_correlation(), c.correlation);
    for (size_t j = 0; j < c.part_inputs.size(); ++j) {
      scape::v1::PartControls* part = pc->add_parts();
      Append(part->mutable_inputs(), c.part_inputs[j].data(), c.part_inputs[j].size());
      AppendRowMajor(part->mutable_map(), c.part_map[j]);
    }
    AppendRowMajor(pc->mutable_unrestricted_map(), c.unrestricted_map);
    AppendRowMajor(pc->mutable_measure_map(), c.measure_map);
  }
  return file;
}

absl::StatusOr<ScapeModel> ModelFromProto(const scape::v1::ScapeModelFile& file) {
  if (file.magic() != "scape-model") {
    return absl::InvalidArgumentError("magic: not a scape model file");
  }
  if (file.format_version() == 1) {
    return absl::InvalidArgumentError(
        "format_version: 1 (pose regressors on axis-angle twists) is no longer supported; this "
        "build reads version 2 (pose regressors on R − I): re-learn the model with `scape learn`");
  }
  if (file.format_version() != kModelFormatVersion) {
    return absl::InvalidArgumentError(absl::StrCat("format_version: ", file.format_version(),
                                                   " is not supported (this build reads ",
                                                   kModelFormatVersion, ")"));
  }
  ScapeModel m;
  m.units = file.units();
  if (file.up_size() != 3) return SizeError("up", file.up_size(), 3);
  m.up = Eigen::Vector3d(file.up(0), file.up(1), file.up(2));

  const auto& mesh = file.template_mesh();
  if (mesh.vertices_size() % 3 != 0) {
    return absl::InvalidArgumentError(absl::StrCat("template_mesh.vertices: ", mesh.vertices_size(),
                                                   " values is not a multiple of 3"));
  }
  if (mesh.faces_size() % 3 != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("template_mesh.faces: ", mesh.faces_size(), " values is not a multiple of 3"));
  }
  m.template_mesh.vertices =
      Eigen::Map<const Vertices>(mesh.vertices().data(), mesh.vertices_size() / 3, 3);
  m.template_mesh.faces = Eigen::Map<const Faces>(mesh.faces().data(), mesh.faces_size() / 3, 3);
  const int nf = m.NumFaces();
  const int nv = m.NumVertices();
  m.face_part.assign(file.face_part().begin(), file.face_part().end());

  std::vector<Joint> joints;
  for (int i = 0; i < file.joints_size(); ++i) {
    const auto& pj = file.joints(i);
    const std::string where = absl::StrCat("joints[", i, "]");
    Joint j;
    j.name = pj.name();
    j.parent = pj.parent();
    if (pj.rest_position_size() != 3)
      return SizeError(where + ".rest_position", pj.rest_position_size(), 3);
    j.rest_position =
        Eigen::Vector3d(pj.rest_position(0), pj.rest_position(1), pj.rest_position(2));
    if (pj.frame_size() == 9) {
      j.frame = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(pj.frame().data());
    } else if (pj.frame_size() != 0) {
      return SizeError(where + ".frame", pj.frame_size(), 9);
    }
    for (const auto& pd : pj.dofs()) {
      if (pd.axis() > 2) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, ".dofs: axis ", pd.axis(), " not in {0,1,2}"));
      }
      j.dofs.push_back(JointDof{static_cast<int>(pd.axis()), pd.min_angle(), pd.max_angle()});
    }
    joints.push_back(std::move(j));
  }
  SCAPE_ASSIGN_OR_RETURN(m.skeleton, Skeleton::Create(std::move(joints)));

  m.pose_joint_offsets.assign(file.pose().joint_offsets().begin(),
                              file.pose().joint_offsets().end());
  m.pose_joints.assign(file.pose().joints().begin(), file.pose().joints().end());
  m.pose_coeffs.assign(file.pose().coeffs().begin(), file.pose().coeffs().end());

  const auto& shape = file.shape();
  const int64_t nd = 9 * static_cast<int64_t>(nf);
  const int k = shape.stddev_size();
  if (shape.mean_size() != nd) return SizeError("shape.mean", shape.mean_size(), nd);
  if (shape.basis_size() != nd * k) return SizeError("shape.basis", shape.basis_size(), nd * k);
  m.shape_mean = Eigen::Map<const Eigen::VectorXd>(shape.mean().data(), nd);
  m.shape_basis = Eigen::Map<const Eigen::MatrixXd>(shape.basis().data(), nd, k);
  m.shape_stddev = Eigen::Map<const Eigen::VectorXd>(shape.stddev().data(), k);

  const auto& jr = file.joint_regressor();
  if (jr.vertex_size() != jr.joint_size() || jr.weight_size() != jr.joint_size()) {
    return absl::InvalidArgumentError("joint_regressor: joint, vertex and weight differ in length");
  }
  const int nj = m.skeleton.NumJoints();
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(jr.joint_size());
  for (int i = 0; i < jr.joint_size(); ++i) {
    if (jr.joint(i) < 0 || jr.joint(i) >= nj) {
      return absl::InvalidArgumentError(absl::StrCat(
          "joint_regressor.joint[", i, "] = ", jr.joint(i), " out of range [0, ", nj, ")"));
    }
    if (jr.vertex(i) < 0 || jr.vertex(i) >= nv) {
      return absl::InvalidArgumentError(absl::StrCat(
          "joint_regressor.vertex[", i, "] = ", jr.vertex(i), " out of range [0, ", nv, ")"));
    }
    t.emplace_back(jr.joint(i), jr.vertex(i), jr.weight(i));
  }
  m.joint_regressor.resize(nj, nv);
  m.joint_regressor.setFromTriplets(t.begin(), t.end());
  for (const auto& [key, value] : file.metadata()) m.metadata[key] = value;
  if (file.has_controls() && file.controls().names_size() > 0) {  // no names: no controls
    const scape::v1::ShapeControls& pc = file.controls();
    ShapeControlMaps& c = m.controls;
    const int nc = pc.names_size();
    c.names.assign(pc.names().begin(), pc.names().end());
    if (pc.mean_size() != nc) return SizeError("controls.mean", pc.mean_size(), nc);
    if (pc.stddev_size() != nc) return SizeError("controls.stddev", pc.stddev_size(), nc);
    c.mean = Eigen::Map<const Eigen::VectorXd>(pc.mean().data(), nc);
    c.stddev = Eigen::Map<const Eigen::VectorXd>(pc.stddev().data(), nc);
    SCAPE_ASSIGN_OR_RETURN(c.correlation,
                           RowMajor(pc.correlation(), nc, nc, "controls.correlation"));
    if (pc.parts_size() != nj) return SizeError("controls.parts", pc.parts_size(), nj);
    for (int j = 0; j < nj; ++j) {
      const auto& part = pc.parts(j);
      c.part_inputs.emplace_back(part.inputs().begin(), part.inputs().end());
      SCAPE_ASSIGN_OR_RETURN(Eigen::MatrixXd map,
                             RowMajor(part.map(), k, 1 + part.inputs_size(),
                                      absl::StrCat("controls.parts[", j, "].map")));
      c.part_map.push_back(std::move(map));
    }
    SCAPE_ASSIGN_OR_RETURN(c.unrestricted_map,
                           RowMajor(pc.unrestricted_map(), k, 1 + nc, "controls.unrestricted_map"));
    SCAPE_ASSIGN_OR_RETURN(c.measure_map,
                           RowMajor(pc.measure_map(), nc, 1 + k, "controls.measure_map"));
  }
  SCAPE_RETURN_IF_ERROR(m.Validate());
  return m;
}

absl::Status SaveModel(const ScapeModel& model, const std::string& path) {
  SCAPE_RETURN_IF_ERROR(model.Validate());
  const scape::v1::ScapeModelFile file = ModelToProto(model);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out)
    return absl::PermissionDeniedError(
        absl::StrCat(path, ": cannot open for writing: ", std::strerror(errno)));
  if (!file.SerializeToOstream(&out))
    return absl::DataLossError(absl::StrCat(path, ": write failed"));
  out.close();
  if (!out) return absl::DataLossError(absl::StrCat(path, ": write failed"));
  return absl::OkStatus();
}

absl::StatusOr<ScapeModel> LoadModel(const std::string& path) {
  SCAPE_ASSIGN_OR_RETURN(const std::string bytes, ReadFileBytes(path));
  scape::v1::ScapeModelFile file;
  if (!file.ParseFromString(bytes)) {
    return absl::DataLossError(absl::StrCat(
        path, ": not a readable model file (truncated or corrupt, ", bytes.size(), " bytes)"));
  }
  auto model = ModelFromProto(file);
  if (!model.ok()) {
    return absl::Status(model.status().code(), absl::StrCat(path, ": ", model.status().message()));
  }
  return model;
}

}  // namespace scape
