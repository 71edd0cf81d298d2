#include "core/measure/measurements.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/geometry/mesh_ops.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

absl::Status Invalid(const std::string& message) {
  return absl::InvalidArgumentError(absl::StrCat("measurements: ", message));
}

double Cross(const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}

// The levels lo, lo + step, …, hi (both ends included, evenly spaced, at least two).
std::vector<double> Levels(double lo, double hi, double step) {
  const int n = std::max(2, static_cast<int>(std::ceil((hi - lo) / step)) + 1);
  std::vector<double> out(n);
  for (int i = 0; i < n; ++i) out[i] = lo + (hi - lo) * i / (n - 1);
  return out;
}

// The largest (or smallest) non-zero girth of the trunk over the band's levels; 0 when no level
// cuts the trunk.
double BandGirth(const TriMesh& mesh, const std::vector<bool>& trunk, double lo, double hi,
                 double step, bool largest) {
  double best = 0;
  for (double z : Levels(lo, hi, step)) {
    const double g = SectionGirth(mesh, trunk, z);
    if (g <= 0) continue;
    if (best == 0 || (largest ? g > best : g < best)) best = g;
  }
  return best;
}

// Sets joint `u`'s DOFs in `body_pose` (clamped to their limits when `within_limits`) so that its
// local rotation turns `dir` onto `target`: damped Gauss-Newton from the current angles, which
// keeps the smallest rotation among the solutions (any twist about the target axis is one). A
// general solver (Ceres) gives the same angles but its set-up costs more than this 3-residual solve.
void AlignArm(const Skeleton& skeleton, int u, const Eigen::Vector3d& dir,
              const Eigen::Vector3d& target, bool within_limits, Eigen::VectorXd* body_pose) {
  const Joint& joint = skeleton.joint(u);
  const int k = static_cast<int>(joint.dofs.size()), offset = skeleton.DofOffset(u);
  if (k == 0) return;
  const auto residual = [&](const Eigen::VectorXd& pose) -> Eigen::VectorXd {
    return skeleton.LocalRotation(u, pose) * dir - target;
  };
  const auto clamp = [&](Eigen::VectorXd* pose) {
    if (!within_limits) return;
    for (int d = 0; d < k; ++d) {
      double& v = (*pose)[offset + d];
      v = std::clamp(v, joint.dofs[d].min_angle, joint.dofs[d].max_angle);
    }
  };
  Eigen::VectorXd pose = *body_pose;
  double cost = residual(pose).squaredNorm(), lambda = 1e-6;
  for (int it = 0; it < 100 && cost > 1e-24; ++it) {
    const Eigen::VectorXd r = residual(pose);
    const Eigen::MatrixXd jac = skeleton.DofJacobian(u, pose, residual);
    const Eigen::MatrixXd normal = jac.transpose() * jac + lambda * Eigen::MatrixXd::Identity(k, k);
    const Eigen::VectorXd step = normal.ldlt().solve(-jac.transpose() * r);
    Eigen::VectorXd trial = pose;
    trial.segment(offset, k) += step;
    clamp(&trial);
    const double trial_cost = residual(trial).squaredNorm();
    if (trial_cost < cost) {
      pose = trial;
      cost = trial_cost;
      lambda = std::max(1e-12, lambda * 0.1);
    } else {
      lambda *= 10;
      if (lambda > 1e6) break;
    }
  }
  *body_pose = pose;
}

}  // namespace

std::vector<std::pair<std::string, double>> MeasurementList(const BodyMeasurements& m) {
  return {{"height", m.height},
          {"arm_span", m.arm_span},
          {"leg_length", m.leg_length},
          {"chest_girth", m.chest_girth},
          {"waist_girth", m.waist_girth},
          {"hip_girth", m.hip_girth},
          {"volume", m.volume},
          {"arm_length", m.arm_length},
          {"shoulder_width", m.shoulder_width}};
}

absl::Status MeasurementOptions::Validate() const {
  if (!(slice_step > 0 && slice_step <= 0.1))
    return absl::InvalidArgumentError("MeasurementOptions.slice_step must be in (0, 0.1] metres");
  const struct {
    const char* name;
    double lo, hi;
  } bands[] = {{"hip_band", hip_band_lo, hip_band_hi},
               {"waist_band", waist_band_lo, waist_band_hi},
               {"chest_band", chest_band_lo, chest_band_hi}};
  if (!(armpit_margin >= 0 && armpit_margin <= 1))
    return absl::InvalidArgumentError("MeasurementOptions.armpit_margin must be in [0, 1]");
  for (const auto& b : bands) {
    if (!(b.lo >= -1 && b.hi <= 2 && b.lo < b.hi)) {
      return absl::InvalidArgumentError(absl::StrCat("MeasurementOptions.", b.name, "_lo/_hi [",
                                                     b.lo, ", ", b.hi,
                                                     "] must satisfy -1 <= lo < hi <= 2"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<MeasurementJoints> FindMeasurementJoints(const Skeleton& skeleton) {
  MeasurementJoints mj;
  const struct {
    const char* name;
    int* index;
  } wanted[] = {{"pelvis", &mj.pelvis},
                {"chest", &mj.chest},
                {"l_upper_arm", &mj.upper_arm[0]},
                {"r_upper_arm", &mj.upper_arm[1]},
                {"l_forearm", &mj.forearm[0]},
                {"r_forearm", &mj.forearm[1]},
                {"l_hand", &mj.hand[0]},
                {"r_hand", &mj.hand[1]},
                {"l_thigh", &mj.thigh[0]},
                {"r_thigh", &mj.thigh[1]}};
  for (const auto& w : wanted) {
    *w.index = skeleton.FindJoint(w.name);
    if (*w.index < 0) {
      return Invalid(absl::StrCat("the skeleton has no joint '", w.name,
                                  "' (the human skeleton's names are needed, "
                                  "core/body/human_skeleton.h)"));
    }
  }
  return mj;
}

std::vector<Eigen::Vector2d> HorizontalSection(const TriMesh& mesh,
                                               const std::vector<bool>& face_mask, double height) {
  std::vector<Eigen::Vector2d> points;
  for (int k = 0; k < mesh.NumFaces(); ++k) {
    if (!face_mask.empty() && !face_mask[k]) continue;
    for (int e = 0; e < 3; ++e) {
      const auto a = mesh.vertices.row(mesh.faces(k, e));
      const auto b = mesh.vertices.row(mesh.faces(k, (e + 1) % 3));
      const bool a_above = a.z() >= height, b_above = b.z() >= height;
      if (a_above == b_above) continue;
      const double t = (height - a.z()) / (b.z() - a.z());
      points.emplace_back(a.x() + t * (b.x() - a.x()), a.y() + t * (b.y() - a.y()));
    }
  }
  return points;
}

double ConvexHullPerimeter(const std::vector<Eigen::Vector2d>& points) {
  if (points.size() < 2) return 0;
  // The hull by cv::convexHull, which takes single-precision points; its perimeter in double
  // precision from the points themselves (cv::arcLength would sum in single precision).
  std::vector<cv::Point2f> p(points.size());
  for (size_t i = 0; i < points.size(); ++i)
    p[i] = {static_cast<float>(points[i].x()), static_cast<float>(points[i].y())};
  std::vector<int> hull;
  cv::convexHull(p, hull, /*clockwise=*/false, /*returnPoints=*/false);
  const size_t n = hull.size();
  double perimeter = 0;
  for (size_t i = 0; i < n; ++i) perimeter += (points[hull[(i + 1) % n]] - points[hull[i]]).norm();
  return perimeter;
}

double SectionGirth(const TriMesh& mesh, const std::vector<bool>& face_mask, double height) {
  return ConvexHullPerimeter(HorizontalSection(mesh, face_mask, height));
}

absl::StatusOr<double> HighestCrossingBelow(const TriMesh& mesh, const Eigen::Vector3d& start) {
  const Eigen::Vector2d p = start.head<2>();
  double best = -std::numeric_limits<double>::infinity();
  for (int k = 0; k < mesh.NumFaces(); ++k) {
    Eigen::Vector3d v[3];
    for (int c = 0; c < 3; ++c) v[c] = mesh.vertices.row(mesh.faces(k, c)).transpose();
    if (std::min({v[0].z(), v[1].z(), v[2].z()}) >= start.z()) continue;
    // Barycentric coordinates of p in the triangle's projection onto the XY plane.
    const Eigen::Vector2d a = v[0].head<2>(), b = v[1].head<2>(), c = v[2].head<2>();
    const double area = Cross(a, b, c);
    if (area == 0) continue;  // a vertical triangle: the line grazes it at most
    const double wa = Cross(b, c, p) / area, wb = Cross(c, a, p) / area, wc = Cross(a, b, p) / area;
    if (wa < 0 || wb < 0 || wc < 0) continue;
    const double z = wa * v[0].z() + wb * v[1].z() + wc * v[2].z();
    if (z < start.z()) best = std::max(best, z);
  }
  if (!std::isfinite(best)) {
    return absl::NotFoundError(absl::StrCat("measurements: no surface below (", start.x(), ", ",
                                            start.y(), ", ", start.z(), ")"));
  }
  return best;
}

absl::StatusOr<BodyMeasurements> MeasureMesh(const TriMesh& mesh, const std::vector<int>& face_part,
                                             const Skeleton& skeleton, const JointPositions& joints,
                                             const MeasurementOptions& options) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  const int nv = mesh.NumVertices(), nf = mesh.NumFaces();
  if (nv == 0 || nf == 0) return Invalid("the mesh has no vertices or no faces");
  if (static_cast<int>(face_part.size()) != nf) {
    return Invalid(
        absl::StrCat("face_part has ", face_part.size(), " entries; the mesh has ", nf, " faces"));
  }
  if (joints.rows() != skeleton.NumJoints()) {
    return Invalid(absl::StrCat("joints has ", joints.rows(), " rows; the skeleton has ",
                                skeleton.NumJoints(), " joints"));
  }
  if (!mesh.vertices.allFinite()) return Invalid("the mesh's vertices are not finite");
  if (!joints.allFinite()) return Invalid("joints are not finite");
  if (mesh.faces.minCoeff() < 0 || mesh.faces.maxCoeff() >= nv)
    return Invalid("the mesh's faces index vertices out of range");
  SCAPE_ASSIGN_OR_RETURN(const MeasurementJoints mj, FindMeasurementJoints(skeleton));

  BodyMeasurements m;
  const double floor = mesh.vertices.col(2).minCoeff();
  m.height = mesh.vertices.col(2).maxCoeff() - floor;
  m.volume = SignedVolume(mesh);

  Eigen::Vector3d arm_axis = (joints.row(mj.hand[1]) - joints.row(mj.hand[0])).transpose();
  arm_axis.z() = 0;
  if (arm_axis.norm() < 1e-6) return Invalid("arm_span: the hand joints are not apart sideways");
  arm_axis.normalize();
  const Eigen::VectorXd along = mesh.vertices * arm_axis;
  m.arm_span = along.maxCoeff() - along.minCoeff();
  const double shoulder_left = joints.row(mj.upper_arm[0]).dot(arm_axis);
  const double shoulder_right = joints.row(mj.upper_arm[1]).dot(arm_axis);
  m.shoulder_width = std::abs(shoulder_right - shoulder_left);
  m.arm_length = 0.5 * ((shoulder_left - along.minCoeff()) + (along.maxCoeff() - shoulder_right));

  const Eigen::Vector3d hips =
      0.5 * (joints.row(mj.thigh[0]) + joints.row(mj.thigh[1])).transpose();
  const absl::StatusOr<double> crotch = HighestCrossingBelow(mesh, hips);
  if (!crotch.ok()) return Invalid("leg_length: no surface below the hip joints' midpoint");
  m.leg_length = *crotch - floor;

  const double hip_z = hips.z();
  const double shoulder_z = 0.5 * (joints(mj.upper_arm[0], 2) + joints(mj.upper_arm[1], 2));
  const double torso = shoulder_z - hip_z;
  if (!(torso > 0)) return Invalid("girths: the shoulder joints are not above the hip joints");
  std::vector<bool> trunk(nf);
  for (int k = 0; k < nf; ++k) {
    const int p = face_part[k];
    trunk[k] = p == mj.pelvis || p == mj.chest || p == mj.thigh[0] || p == mj.thigh[1];
  }
  // The armpits: the lowest vertex above the chest band's start that lies sideways beyond 1.1 × the
  // shoulder joints' half-spacing (in the T-pose, the underside of the arm at the shoulder).
  const Eigen::Vector3d shoulders =
      0.5 * (joints.row(mj.upper_arm[0]) + joints.row(mj.upper_arm[1])).transpose();
  const double half_spacing =
      0.5 * std::abs((joints.row(mj.upper_arm[1]) - joints.row(mj.upper_arm[0])).dot(arm_axis));
  const double chest_lo = hip_z + options.chest_band_lo * torso;
  double armpit_z = std::numeric_limits<double>::infinity();
  for (int v = 0; v < nv; ++v) {
    const Eigen::Vector3d p = mesh.vertices.row(v).transpose();
    if (p.z() > chest_lo && std::abs((p - shoulders).dot(arm_axis)) > 1.1 * half_spacing)
      armpit_z = std::min(armpit_z, p.z());
  }
  const double chest_hi = std::max(chest_lo, std::min(hip_z + options.chest_band_hi * torso,
                                                      armpit_z - options.armpit_margin * torso));
  const struct {
    const char* name;
    double lo, hi;
    bool largest;
    double* out;
  } girths[] = {{"chest_girth", chest_lo, chest_hi, true, &m.chest_girth},
                {"waist_girth", hip_z + options.waist_band_lo * torso,
                 hip_z + options.waist_band_hi * torso, false, &m.waist_girth},
                {"hip_girth", hip_z + options.hip_band_lo * torso,
                 hip_z + options.hip_band_hi * torso, true, &m.hip_girth}};
  for (const auto& g : girths) {
    *g.out = BandGirth(mesh, trunk, g.lo, g.hi, options.slice_step, g.largest);
    if (*g.out <= 0) {
      return Invalid(absl::StrCat(g.name,
                                  ": the trunk (pelvis, chest and thigh faces) has no "
                                  "section between z = ",
                                  g.lo, " and ", g.hi));
    }
  }
  return m;
}

absl::StatusOr<BodyParams> CanonicalPose(const Synthesizer& synthesizer,
                                         const Eigen::VectorXd& betas) {
  BodyParams shape;
  shape.betas = betas;
  return CanonicalPose(synthesizer, shape);
}

absl::StatusOr<BodyParams> CanonicalPose(const Synthesizer& synthesizer, const BodyParams& shape) {
  const ScapeModel& model = synthesizer.model();
  const Skeleton& skeleton = model.skeleton;
  SCAPE_ASSIGN_OR_RETURN(const MeasurementJoints mj, FindMeasurementJoints(skeleton));
  BodyParams params;
  params.body_pose = Eigen::VectorXd::Zero(skeleton.NumPoseDofs());
  params.betas = shape.betas;
  params.part_betas = shape.part_betas;
  BodyMesh body;
  SCAPE_RETURN_IF_ERROR(synthesizer.Synthesize(params, &body));
  // In the rest pose every part's world rotation is the identity, so an upper-arm joint's local
  // rotation turns the whole arm about the shoulder. The synthesized arm does not follow its
  // part's rotation exactly (the least-squares stitching at the shoulder, the regressed joints),
  // so the shoulder's aim is corrected by what the synthesized body shows, a few times.
  Eigen::Vector3d dir[2], target[2], aim[2];
  for (int s = 0; s < 2; ++s) {
    const Eigen::Vector3d shoulder = body.joints.row(mj.upper_arm[s]).transpose();
    const Eigen::Vector3d elbow = body.joints.row(mj.forearm[s]).transpose();
    const Eigen::Vector3d wrist = body.joints.row(mj.hand[s]).transpose();
    if ((elbow - shoulder).norm() < 1e-6 || (wrist - elbow).norm() < 1e-6)
      return Invalid("CanonicalPose: an arm's shoulder, elbow and wrist joints coincide");
    // Straighten the elbow: the forearm in line with the upper arm.
    AlignArm(skeleton, mj.forearm[s], (wrist - elbow).normalized(), (elbow - shoulder).normalized(),
             /*within_limits=*/false, &params.body_pose);
    dir[s] = ((elbow - shoulder) +
              skeleton.LocalRotation(mj.forearm[s], params.body_pose) * (wrist - elbow))
                 .normalized();
    target[s] = aim[s] = Eigen::Vector3d(s == 0 ? -1.0 : 1.0, 0.0, 0.0);
  }
  for (int round = 0; round < 4; ++round) {
    for (int s = 0; s < 2; ++s)
      AlignArm(skeleton, mj.upper_arm[s], dir[s], aim[s], /*within_limits=*/true,
               &params.body_pose);
    SCAPE_RETURN_IF_ERROR(synthesizer.Synthesize(params, &body));
    double worst = 0;
    for (int s = 0; s < 2; ++s) {
      const Eigen::Vector3d got =
          (body.joints.row(mj.hand[s]) - body.joints.row(mj.upper_arm[s])).transpose().normalized();
      worst = std::max(worst, (got - target[s]).norm());
      aim[s] = (aim[s] + target[s] - got).normalized();
    }
    if (worst < 1e-4) break;
  }
  return params;
}

absl::StatusOr<BodyMeasurements> MeasureBody(const Synthesizer& synthesizer,
                                             const Eigen::VectorXd& betas,
                                             const MeasurementOptions& options) {
  BodyParams shape;
  shape.betas = betas;
  return MeasureBody(synthesizer, shape, options);
}

absl::StatusOr<BodyMeasurements> MeasureBody(const Synthesizer& synthesizer,
                                             const BodyParams& shape,
                                             const MeasurementOptions& options) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  const ScapeModel& model = synthesizer.model();
  if ((model.up - Eigen::Vector3d::UnitZ()).norm() > 1e-6)
    return Invalid("the model's up must be +Z");
  SCAPE_ASSIGN_OR_RETURN(const BodyParams params, CanonicalPose(synthesizer, shape));
  BodyMesh body;
  SCAPE_RETURN_IF_ERROR(synthesizer.Synthesize(params, &body));
  const TriMesh mesh{body.vertices, model.template_mesh.faces};
  return MeasureMesh(mesh, model.face_part, model.skeleton, body.joints, options);
}

}  // namespace scape
