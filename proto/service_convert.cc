#include "proto/service_convert.h"

#include <cmath>
#include <set>

#include "absl/strings/str_cat.h"
#include "core/measure/shape_controls.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

absl::Status Bad(const std::string& field, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
}

template <typename Repeated>
absl::Status CheckFinite(const Repeated& values, const std::string& field) {
  for (int i = 0; i < values.size(); ++i)
    if (!std::isfinite(values.Get(i)))
      return Bad(absl::StrCat(field, "[", i, "]"),
                 absl::StrCat("not a finite number (", values.Get(i), ")"));
  return absl::OkStatus();
}

template <typename Repeated>
absl::Status CheckCount(const Repeated& values, const std::string& field, int want) {
  if (values.size() != want)
    return Bad(field, absl::StrCat(values.size(), " values, ", want, " are needed"));
  return CheckFinite(values, field);
}

bool ValidCameraName(const std::string& name) {
  if (name.empty() || static_cast<int>(name.size()) > kMaxCameraNameChars) return false;
  for (char c : name)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.'))
      return false;
  return true;
}

template <typename Repeated>
Eigen::VectorXd ToVector(const Repeated& values) {
  Eigen::VectorXd v(values.size());
  for (int i = 0; i < values.size(); ++i) v[i] = values.Get(i);
  return v;
}

template <typename Repeated>
void Append(const Eigen::Ref<const Eigen::VectorXd>& v, Repeated* out) {
  for (int i = 0; i < v.size(); ++i) out->Add(v[i]);
}

// Appends (name, value) measurements to a repeated Measurement field.
void AddMeasurements(const std::vector<std::pair<std::string, double>>& list,
                     google::protobuf::RepeatedPtrField<v1::Measurement>* out) {
  for (const auto& [name, value] : list) {
    v1::Measurement* m = out->Add();
    m->set_name(name);
    m->set_value(value);
  }
}

}  // namespace

absl::StatusOr<CameraRig> RigFromProto(const v1::Rig& rig, const std::string& field,
                                       int max_cameras, int max_image_side) {
  if (rig.cameras_size() == 0) return Bad(field + ".cameras", "no cameras");
  if (rig.cameras_size() > max_cameras)
    return Bad(field + ".cameras",
               absl::StrCat(rig.cameras_size(), " cameras, at most ", max_cameras, " are allowed"));
  CameraRig out;
  std::set<std::string> names;
  for (int i = 0; i < rig.cameras_size(); ++i) {
    const v1::Camera& c = rig.cameras(i);
    const std::string f = absl::StrCat(field, ".cameras[", i, "]");
    if (!ValidCameraName(c.name()))
      return Bad(f + ".name", absl::StrCat("\"", c.name(), "\" is not 1..", kMaxCameraNameChars,
                                           " characters of [A-Za-z0-9_.-]"));
    if (!names.insert(c.name()).second)
      return Bad(f + ".name", absl::StrCat("\"", c.name(), "\" names two cameras"));
    if (c.width() < 1 || c.width() > static_cast<uint32_t>(max_image_side))
      return Bad(f + ".width", absl::StrCat(c.width(), " is not in 1..", max_image_side));
    if (c.height() < 1 || c.height() > static_cast<uint32_t>(max_image_side))
      return Bad(f + ".height", absl::StrCat(c.height(), " is not in 1..", max_image_side));
    SCAPE_RETURN_IF_ERROR(CheckCount(c.k(), f + ".K", 9));
    SCAPE_RETURN_IF_ERROR(CheckCount(c.r(), f + ".R", 9));
    SCAPE_RETURN_IF_ERROR(CheckCount(c.t(), f + ".t", 3));
    if (c.dist_size() != 0 && c.dist_size() != 4 && c.dist_size() != 5)
      return Bad(f + ".dist", absl::StrCat(c.dist_size(), " values, 0, 4 or 5 are needed"));
    SCAPE_RETURN_IF_ERROR(CheckFinite(c.dist(), f + ".dist"));
    Camera cam;
    cam.name = c.name();
    cam.width = static_cast<int>(c.width());
    cam.height = static_cast<int>(c.height());
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) {
        cam.K(r, k) = c.k(3 * r + k);
        cam.cam_from_world.rotation(r, k) = c.r(3 * r + k);
      }
    for (int k = 0; k < 3; ++k) cam.cam_from_world.translation[k] = c.t(k);
    for (int k = 0; k < c.dist_size(); ++k) cam.dist[k] = c.dist(k);
    out.cameras.push_back(std::move(cam));
  }
  if (rig.up_size() != 0) {
    SCAPE_RETURN_IF_ERROR(CheckCount(rig.up(), field + ".up", 3));
    const Eigen::Vector3d up(rig.up(0), rig.up(1), rig.up(2));
    if (!(up.norm() > 1e-9)) return Bad(field + ".up", "the zero vector");
    out.up = up.normalized();
  }
  if (absl::Status s = out.Validate(); !s.ok()) return Bad(field, std::string(s.message()));
  return out;
}

void RigToProto(const CameraRig& rig, v1::Rig* out) {
  out->Clear();
  for (const Camera& cam : rig.cameras) {
    v1::Camera* c = out->add_cameras();
    c->set_name(cam.name);
    c->set_width(cam.width);
    c->set_height(cam.height);
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) {
        c->add_k(cam.K(r, k));
        c->add_r(cam.cam_from_world.rotation(r, k));
      }
    for (int k = 0; k < 3; ++k) c->add_t(cam.cam_from_world.translation[k]);
    for (int k = 0; k < 5; ++k) c->add_dist(cam.dist[k]);
  }
  for (int k = 0; k < 3; ++k) out->add_up(rig.up[k]);
}

bool HasBody(const v1::BodyParams& body) {
  return body.betas_size() + body.body_pose_size() + body.global_orient_size() +
             body.transl_size() >
         0;
}

absl::StatusOr<BodyParams> BodyParamsFromProto(const v1::BodyParams& body, const ScapeModel& model,
                                               const std::string& field) {
  BodyParams p;
  const int dofs = model.skeleton.NumPoseDofs();
  if (body.betas_size() > model.NumBetas())
    return Bad(field + ".betas", absl::StrCat(body.betas_size(), " values, the model has ",
                                              model.NumBetas(), " shape components"));
  SCAPE_RETURN_IF_ERROR(CheckFinite(body.betas(), field + ".betas"));
  p.betas = ToVector(body.betas());
  if (body.body_pose_size() != 0) {
    SCAPE_RETURN_IF_ERROR(CheckCount(body.body_pose(), field + ".body_pose", dofs));
    p.body_pose = ToVector(body.body_pose());
  } else {
    p.body_pose = Eigen::VectorXd::Zero(dofs);
  }
  if (body.global_orient_size() != 0) {
    SCAPE_RETURN_IF_ERROR(CheckCount(body.global_orient(), field + ".global_orient", 3));
    p.global_orient = ToVector(body.global_orient());
  }
  if (body.transl_size() != 0) {
    SCAPE_RETURN_IF_ERROR(CheckCount(body.transl(), field + ".transl", 3));
    p.transl = ToVector(body.transl());
  }
  model.skeleton.ClampToLimits(&p.body_pose);
  return p;
}

void BodyParamsToProto(const BodyParams& params, v1::BodyParams* out) {
  out->Clear();
  Append(params.betas, out->mutable_betas());
  Append(params.body_pose, out->mutable_body_pose());
  Append(params.global_orient, out->mutable_global_orient());
  Append(params.transl, out->mutable_transl());
}

absl::StatusOr<SequenceFitOptions> FitOptionsFromProto(const v1::FitOptions& o,
                                                       const SequenceFitOptions& defaults,
                                                       int max_threads, int num_betas,
                                                       const std::string& field) {
  SequenceFitOptions out = defaults;
  const auto search = [&](const v1::SearchOptions& s, const std::string& f,
                          BodyFitOptions* kind) -> absl::Status {
    AnnealedSearchOptions* dst = &kind->search;
    if (s.particles() != 0) {
      if (s.particles() < static_cast<uint32_t>(kMinParticles) ||
          s.particles() > static_cast<uint32_t>(kMaxParticles))
        return Bad(f + ".particles",
                   absl::StrCat(s.particles(), " is not in ", kMinParticles, "..", kMaxParticles));
      dst->particles = static_cast<int>(s.particles());
    }
    if (s.layers() != 0) {
      if (s.layers() > static_cast<uint32_t>(kMaxLayers))
        return Bad(f + ".layers", absl::StrCat(s.layers(), " is not in 1..", kMaxLayers));
      dst->layers = static_cast<int>(s.layers());
      kind->refine_only = false;  // layers given: the particle search runs
    }
    if (s.has_refine_sweeps()) {
      if (s.refine_sweeps() > static_cast<uint32_t>(kMaxRefineSweeps))
        return Bad(f + ".refine_sweeps",
                   absl::StrCat(s.refine_sweeps(), " is not in 0..", kMaxRefineSweeps));
      kind->refine_sweeps = static_cast<int>(s.refine_sweeps());
    }
    if (s.has_outline_iterations()) {
      if (s.outline_iterations() > static_cast<uint32_t>(kMaxOutlineIterations))
        return Bad(f + ".outline_iterations",
                   absl::StrCat(s.outline_iterations(), " is not in 0..", kMaxOutlineIterations));
      kind->contour.iterations = static_cast<int>(s.outline_iterations());
    }
    return absl::OkStatus();
  };
  SCAPE_RETURN_IF_ERROR(search(o.cold(), field + ".cold", &out.cold));
  SCAPE_RETURN_IF_ERROR(search(o.track(), field + ".track", &out.track));
  if (o.threads() != 0) {
    if (o.threads() > static_cast<uint32_t>(max_threads))
      return Bad(field + ".threads", absl::StrCat(o.threads(), " is not in 1..", max_threads));
    out.cold.search.threads = out.track.search.threads = static_cast<int>(o.threads());
  }
  if (o.has_betas()) {
    if (o.betas() > static_cast<uint32_t>(num_betas))
      return Bad(field + ".betas", absl::StrCat(o.betas(), " is not in 0..", num_betas,
                                                " (the model's shape components)"));
    out.cold.betas = out.track.betas = static_cast<int>(o.betas());
  } else {
    out.cold.betas = std::min(out.cold.betas, num_betas);
    out.track.betas = std::min(out.track.betas, num_betas);
  }
  if (o.has_seed()) out.cold.search.seed = out.track.search.seed = o.seed();
  if (!std::isfinite(o.frame_time_budget_s()) || o.frame_time_budget_s() < 0 ||
      o.frame_time_budget_s() > kMaxFrameTimeBudgetS)
    return Bad(field + ".frame_time_budget_s",
               absl::StrCat(o.frame_time_budget_s(), " is not in [0, ", kMaxFrameTimeBudgetS, "]"));
  out.cold.search.time_budget_s = out.track.search.time_budget_s = o.frame_time_budget_s();
  if (o.has_shape_frames()) {
    if (o.shape_frames() < 1 || o.shape_frames() > static_cast<uint32_t>(kMaxShapeFrames))
      return Bad(field + ".shape_frames",
                 absl::StrCat(o.shape_frames(), " is not in 1..", kMaxShapeFrames));
    out.shape_frames = static_cast<int>(o.shape_frames());
  }
  if (o.has_shape_rounds()) {
    if (o.shape_rounds() > 8)
      return Bad(field + ".shape_rounds", absl::StrCat(o.shape_rounds(), " is not in 0..8"));
    out.shape_rounds = static_cast<int>(o.shape_rounds());
  }
  if (o.has_motion_prior_stddev()) {
    if (!(o.motion_prior_stddev() >= 0 && o.motion_prior_stddev() <= 1))
      return Bad(field + ".motion_prior_stddev",
                 absl::StrCat(o.motion_prior_stddev(), " is not in [0, 1]"));
    out.motion_prior_stddev = o.motion_prior_stddev();
  }
  if (o.has_motion_prediction()) {
    if (!(o.motion_prediction() >= 0 && o.motion_prediction() <= 1))
      return Bad(field + ".motion_prediction",
                 absl::StrCat(o.motion_prediction(), " is not in [0, 1]"));
    out.motion_prediction = o.motion_prediction();
  }
  if (o.has_lost_threshold()) {
    if (!(o.lost_threshold() >= 0 && o.lost_threshold() <= 1))
      return Bad(field + ".lost_threshold", absl::StrCat(o.lost_threshold(), " is not in [0, 1]"));
    out.lost_threshold = o.lost_threshold();
  }
  if (o.has_hierarchical()) out.cold.hierarchical = out.track.hierarchical = o.hierarchical();
  if (o.has_kinematic_jumps()) out.kinematic_jumps = o.kinematic_jumps();
  if (o.has_cost_a()) {
    if (!(o.cost_a() > 0 && o.cost_a() < 1))
      return Bad(field + ".cost_a", absl::StrCat(o.cost_a(), " is not in (0, 1)"));
    out.evaluator.cost.a = o.cost_a();
  }
  if (o.has_supersample()) {
    if (o.supersample() != 1 && o.supersample() != 2 && o.supersample() != 4)
      return Bad(field + ".supersample", absl::StrCat(o.supersample(), " is not 1, 2 or 4"));
    out.evaluator.supersample = static_cast<int>(o.supersample());
  }
  if (o.has_cold_restarts()) {
    if (o.cold_restarts() < 1 || o.cold_restarts() > 16)
      return Bad(field + ".cold_restarts", absl::StrCat(o.cold_restarts(), " is not in 1..16"));
    out.cold_restarts = static_cast<int>(o.cold_restarts());
  }
  if (o.has_low_detail_faces()) {
    if (o.low_detail_faces() != 0 && (o.low_detail_faces() < 100 || o.low_detail_faces() > 1000000))
      return Bad(field + ".low_detail_faces",
                 absl::StrCat(o.low_detail_faces(), " is not 0 or in 100..1000000"));
    out.evaluator.low_detail_faces = static_cast<int>(o.low_detail_faces());
  }
  if (absl::Status s = out.Validate(); !s.ok()) return Bad(field, std::string(s.message()));
  return out;
}

void FitOptionsToProto(const SequenceFitOptions& o, v1::FitOptions* out) {
  out->mutable_cold()->set_particles(o.cold.search.particles);
  out->mutable_cold()->set_layers(o.cold.search.layers);
  out->mutable_cold()->set_refine_sweeps(o.cold.refine_sweeps);
  out->mutable_cold()->set_outline_iterations(o.cold.contour.iterations);
  out->mutable_track()->set_particles(o.track.search.particles);
  // Layers 0 on the wire: the default, which is no particle search on tracked frames.
  out->mutable_track()->set_layers(o.track.refine_only ? 0 : o.track.search.layers);
  out->mutable_track()->set_refine_sweeps(o.track.refine_sweeps);
  out->mutable_track()->set_outline_iterations(o.track.contour.iterations);
  out->set_threads(o.cold.search.threads);
  out->set_betas(o.cold.betas);
  out->set_seed(o.cold.search.seed);
  out->set_frame_time_budget_s(o.cold.search.time_budget_s);
  out->set_shape_frames(o.shape_frames);
  out->set_shape_rounds(o.shape_rounds);
  out->set_motion_prior_stddev(o.motion_prior_stddev);
  out->set_motion_prediction(o.motion_prediction);
  out->set_lost_threshold(o.lost_threshold);
  out->set_hierarchical(o.cold.hierarchical);
  out->set_kinematic_jumps(o.kinematic_jumps);
  out->set_cost_a(o.evaluator.cost.a);
  out->set_low_detail_faces(o.evaluator.low_detail_faces);
  out->set_supersample(o.evaluator.supersample);
  out->set_cold_restarts(o.cold_restarts);
  out->mutable_known_measurements()->insert(o.known_measurements.begin(),
                                            o.known_measurements.end());
}

void SequenceShapeToProto(const SequenceShape& shape, v1::SequenceShape* out) {
  out->set_frames(shape.frames);
  if (shape.measured) {
    AddMeasurements(MeasurementList(shape.measurements), out->mutable_measurements());
    AddMeasurements(MeasurementList(shape.spread), out->mutable_spread());
  }
  out->set_variation_mm(shape.variation_mm);
  out->set_variation_sd_mm(shape.variation_sd_mm);
  out->mutable_vertices()->Reserve(static_cast<int>(shape.vertices.size()));
  for (Eigen::Index v = 0; v < shape.vertices.rows(); ++v)
    for (int k = 0; k < 3; ++k) out->add_vertices(static_cast<float>(shape.vertices(v, k)));
}

void FrameFitToProto(const FrameFitResult& fit, v1::FrameResult* out) {
  out->set_index(fit.frame);
  out->set_timestamp_s(fit.timestamp_s);
  BodyParamsToProto(fit.params, out->mutable_params());
  for (const auto& [name, p] : fit.joints) {
    v1::NamedPoint* j = out->add_joints();
    j->set_name(name);
    j->set_x(p.x());
    j->set_y(p.y());
    j->set_z(p.z());
  }
  AddMeasurements(fit.measurements, out->mutable_measurements());
  for (size_t v = 0; v < fit.per_view.size(); ++v) {
    v1::ViewScore* s = out->add_views();
    s->set_camera(v < fit.views.size() ? fit.views[v] : "");
    s->set_precision(fit.per_view[v].precision);
    s->set_recall(fit.per_view[v].recall);
    s->set_cost(fit.per_view[v].cost);
  }
  out->set_cost(fit.cost);
  out->set_precision(fit.precision);
  out->set_recall(fit.recall);
  out->set_evaluations(fit.evaluations);
  out->set_fit_seconds(fit.seconds);
  out->set_tracked(fit.tracked);
  out->set_stopped(fit.stopped);
  for (int b = 0; b < fit.shape.size(); ++b) out->add_sequence_shape(fit.shape[b]);
}

absl::StatusOr<FrameFitResult> FrameFitFromProto(const v1::FrameResult& r) {
  FrameFitResult fit;
  if (r.index() < 0 || r.index() > INT32_MAX)
    return Bad("result.index", absl::StrCat(r.index(), " is out of range"));
  fit.frame = static_cast<int>(r.index());
  fit.timestamp_s = r.timestamp_s();
  const v1::BodyParams& b = r.params();
  if (b.global_orient_size() != 3 || b.transl_size() != 3)
    return Bad("result.params", "global_orient and transl need 3 values each");
  fit.params.betas = ToVector(b.betas());
  fit.params.body_pose = ToVector(b.body_pose());
  fit.params.global_orient = ToVector(b.global_orient());
  fit.params.transl = ToVector(b.transl());
  for (const v1::NamedPoint& j : r.joints())
    fit.joints.emplace_back(j.name(), Eigen::Vector3d(j.x(), j.y(), j.z()));
  for (const v1::Measurement& m : r.measurements())
    fit.measurements.emplace_back(m.name(), m.value());
  for (const v1::ViewScore& v : r.views()) {
    fit.views.push_back(v.camera());
    SilhouetteScore s;
    s.precision = v.precision();
    s.recall = v.recall();
    s.cost = v.cost();
    fit.per_view.push_back(s);
  }
  fit.cost = r.cost();
  fit.precision = r.precision();
  fit.recall = r.recall();
  fit.evaluations = r.evaluations();
  fit.seconds = r.fit_seconds();
  fit.tracked = r.tracked();
  fit.stopped = r.stopped();
  return fit;
}

void ModelInfoToProto(const ScapeModel& model, bool include_template, v1::ModelInfo* out) {
  out->set_vertices(model.NumVertices());
  out->set_faces(model.NumFaces());
  out->set_betas(model.NumBetas());
  const Skeleton& sk = model.skeleton;
  for (int j = 0; j < sk.NumJoints(); ++j) {
    const Joint& joint = sk.joint(j);
    v1::JointInfo* ji = out->add_joints();
    ji->set_name(joint.name);
    ji->set_parent(joint.parent);
    ji->set_x(joint.rest_position.x());
    ji->set_y(joint.rest_position.y());
    ji->set_z(joint.rest_position.z());
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) ji->add_frame(joint.frame(r, k));
    if (joint.parent < 0) continue;
    for (size_t d = 0; d < joint.dofs.size(); ++d) {
      v1::DofInfo* di = out->add_dofs();
      di->set_name(sk.DofName(sk.DofOffset(j) + static_cast<int>(d)));
      di->set_min_angle(joint.dofs[d].min_angle);
      di->set_max_angle(joint.dofs[d].max_angle);
      di->set_joint(j);
      di->set_axis(joint.dofs[d].axis);
    }
  }
  for (int k = 0; k < 3; ++k) out->add_up(model.up[k]);
  for (const auto& [key, value] : model.metadata) (*out->mutable_metadata())[key] = value;
  const ShapeControlMaps& controls = model.controls;
  for (size_t c = 0; c < controls.names.size(); ++c) {
    v1::ShapeControlInfo* info = out->add_controls();
    info->set_name(controls.names[c]);
    info->set_unit(ShapeControlSpecs()[c].unit);  // the names are the specs' (Validate)
    info->set_mean(controls.mean[c]);
    info->set_stddev(controls.stddev[c]);
  }
  if (include_template) {
    const TriMesh& m = model.template_mesh;
    out->mutable_template_vertices()->Reserve(3 * m.NumVertices());
    for (int v = 0; v < m.NumVertices(); ++v)
      for (int k = 0; k < 3; ++k) out->add_template_vertices(m.vertices(v, k));
    out->mutable_template_faces()->Reserve(3 * m.NumFaces());
    for (int f = 0; f < m.NumFaces(); ++f)
      for (int k = 0; k < 3; ++k) out->add_template_faces(m.faces(f, k));
  }
}

absl::StatusOr<Skeleton> SkeletonFromProto(const v1::ModelInfo& info) {
  std::vector<Joint> joints(info.joints_size());
  for (int j = 0; j < info.joints_size(); ++j) {
    const v1::JointInfo& ji = info.joints(j);
    joints[j].name = ji.name();
    joints[j].parent = ji.parent();
    joints[j].rest_position = Eigen::Vector3d(ji.x(), ji.y(), ji.z());
    if (ji.frame_size() == 9)
      for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 3; ++k) joints[j].frame(r, k) = ji.frame(3 * r + k);
  }
  for (int i = 0; i < info.dofs_size(); ++i) {
    const v1::DofInfo& d = info.dofs(i);
    if (d.joint() < 0 || d.joint() >= info.joints_size())
      return Bad(absl::StrCat("dofs[", i, "].joint"), "out of range");
    JointDof dof;
    dof.axis = static_cast<int>(d.axis());
    dof.min_angle = d.min_angle();
    dof.max_angle = d.max_angle();
    joints[d.joint()].dofs.push_back(dof);
  }
  return Skeleton::Create(std::move(joints));
}

}  // namespace scape
