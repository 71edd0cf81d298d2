#include "core/databases/procedural_body.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/body/human_skeleton.h"
#include "core/body/rotation.h"
#include "core/geometry/implicit_mesh.h"
#include "core/geometry/mesh_ops.h"
#include "core/geometry/remesh.h"
#include "core/util/log.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kPi = std::numbers::pi;
constexpr double kTemplateHeight = 1.75;

// ---------------------------------------------------------------------------------------------
// The implicit body: smooth union of primitives with approximate signed distances (metres).

struct Primitive {
  enum Kind { kEllipsoid, kCone } kind = kEllipsoid;
  Vec3 a = Vec3::Zero(), b = Vec3::Zero();  // ellipsoid: centre a; cone: axis a → b
  Vec3 radii = Vec3::Ones();                // ellipsoid semi-axes
  double ra = 0, rb = 0;                    // cone radii at a and b
  double flatten_z = 1.0;                   // cone: cross-section scale along world z
  double blend = 0.02;                      // smooth-union radius with what came before
  Eigen::AlignedBox3d bounds;
};

double Distance(const Primitive& p, const Vec3& x) {
  if (p.kind == Primitive::kEllipsoid) {
    const Vec3 q = x - p.a;
    const double k0 = q.cwiseQuotient(p.radii).norm();
    const double k1 = q.cwiseQuotient(p.radii.cwiseProduct(p.radii)).norm();
    if (k1 < 1e-12) return -p.radii.minCoeff();
    return k0 * (k0 - 1.0) / k1;
  }
  Vec3 q = x - p.a;
  q.z() /= p.flatten_z;
  Vec3 axis = p.b - p.a;
  axis.z() /= p.flatten_z;
  const double t = std::clamp(q.dot(axis) / axis.squaredNorm(), 0.0, 1.0);
  return (q - t * axis).norm() * std::min(1.0, p.flatten_z) - (p.ra + t * (p.rb - p.ra));
}

double SmoothMin(double a, double b, double k) {
  const double h = std::max(k - std::abs(a - b), 0.0) / k;
  return std::min(a, b) - h * h * k * 0.25;
}

class BodyField {
 public:
  BodyField() { Build(); }

  double operator()(const Vec3& x) const {
    constexpr double kFar = 0.05;
    double d = kFar;
    for (const Primitive& p : prims_) {
      if (p.bounds.exteriorDistance(x) > 0) continue;
      d = SmoothMin(d, Distance(p, x), p.blend);
    }
    return std::min(d, kFar);
  }

  Vec3 Gradient(const Vec3& x) const {
    constexpr double h = 1e-5;
    Vec3 g;
    for (int c = 0; c < 3; ++c) {
      Vec3 lo = x, hi = x;
      lo[c] -= h;
      hi[c] += h;
      g[c] = ((*this)(hi) - (*this)(lo)) / (2 * h);
    }
    return g;
  }

  // Newton steps onto the zero set along the gradient.
  Vec3 Project(const Vec3& x) const {
    Vec3 p = x;
    for (int it = 0; it < 4; ++it) {
      const double f = (*this)(p);
      if (std::abs(f) < 1e-7) break;
      const Vec3 g = Gradient(p);
      const double g2 = g.squaredNorm();
      if (g2 < 1e-12) break;
      Vec3 step = f * g / g2;
      if (step.norm() > 0.01) step *= 0.01 / step.norm();  // bounded: never run off the surface
      p -= step;
    }
    return p;
  }

  Eigen::AlignedBox3d Box() const {
    Eigen::AlignedBox3d box;
    for (const Primitive& p : prims_) box.extend(p.bounds);
    return box;
  }

 private:
  void Ellipsoid(Vec3 c, Vec3 r, double blend) {
    Primitive p;
    p.kind = Primitive::kEllipsoid;
    p.a = c;
    p.radii = r;
    p.blend = blend;
    Add(p, c - r, c + r);
  }
  void Cone(Vec3 a, Vec3 b, double ra, double rb, double blend, double flatten_z = 1.0) {
    Primitive p;
    p.kind = Primitive::kCone;
    p.a = a;
    p.b = b;
    p.ra = ra;
    p.rb = rb;
    p.flatten_z = flatten_z;
    p.blend = blend;
    const double r = std::max(ra, rb);
    Add(p, a.cwiseMin(b) - Vec3::Constant(r), a.cwiseMax(b) + Vec3::Constant(r));
  }
  void Add(Primitive p, const Vec3& lo, const Vec3& hi) {
    const Vec3 margin = Vec3::Constant(0.06);  // > the far clamp: culling never changes the sign
    p.bounds = Eigen::AlignedBox3d(lo - margin, hi + margin);
    prims_.push_back(p);
  }

  // Primitives laid on HumanJoints(1.75): joints at pelvis z 0.98, chest 1.1025, neck (0, 0.0175,
  // 1.4315), shoulders (±0.1925, 0, 1.40), elbows x ±0.518, wrists ±0.7735, hips (±0.0963, 0,
  // 0.9275), knees z 0.499, ankles (±0.0963, −0.0175, 0.068). Left is −X, the body faces +Y.
  void Build() {
    // Torso.
    Ellipsoid({0, -0.01, 0.95}, {0.165, 0.115, 0.12}, 0.03);
    Ellipsoid({0, 0.0, 1.08}, {0.145, 0.10, 0.13}, 0.05);
    Ellipsoid({0, 0.0, 1.24}, {0.155, 0.11, 0.16}, 0.05);
    Cone({-0.16, -0.01, 1.37}, {0.16, -0.01, 1.37}, 0.068, 0.068, 0.05);
    for (double s : {-1.0, 1.0}) {
      Ellipsoid({s * 0.07, -0.055, 0.91}, {0.085, 0.075, 0.095}, 0.03);  // buttock
      Ellipsoid({s * 0.075, 0.065, 1.27}, {0.07, 0.05, 0.06}, 0.04);     // pectoral
    }
    // Neck and head.
    Cone({0, 0, 1.36}, {0, 0.015, 1.53}, 0.056, 0.05, 0.03);
    Ellipsoid({0, 0.015, 1.635}, {0.077, 0.097, 0.115}, 0.03);
    Ellipsoid({0, 0.045, 1.565}, {0.055, 0.055, 0.045}, 0.03);  // jaw
    Ellipsoid({0, 0.108, 1.625}, {0.013, 0.02, 0.024}, 0.012);  // nose
    for (double s : {-1.0, 1.0}) {
      // Arm (T-pose along ±X, palm down).
      Ellipsoid({s * 0.195, -0.005, 1.395}, {0.075, 0.062, 0.06}, 0.03);  // deltoid
      Cone({s * 0.19, 0, 1.40}, {s * 0.518, 0, 1.40}, 0.05, 0.038, 0.02);
      Ellipsoid({s * 0.35, 0.01, 1.398}, {0.085, 0.038, 0.036}, 0.02);  // biceps
      Cone({s * 0.518, 0, 1.40}, {s * 0.7735, 0, 1.40}, 0.04, 0.027, 0.015, 0.75);
      Ellipsoid({s * 0.59, 0.0, 1.40}, {0.08, 0.042, 0.034}, 0.02);  // forearm muscles
      // Hand: palm, fingers as a mitten, thumb.
      Ellipsoid({s * 0.835, 0.0, 1.40}, {0.06, 0.046, 0.018}, 0.015);
      Ellipsoid({s * 0.905, 0.0, 1.398}, {0.06, 0.043, 0.0135}, 0.012);
      Cone({s * 0.80, 0.035, 1.395}, {s * 0.86, 0.07, 1.39}, 0.013, 0.011, 0.01);
      // Leg.
      Cone({s * 0.09, 0, 0.93}, {s * 0.0963, 0, 0.499}, 0.078, 0.05, 0.02);
      Ellipsoid({s * 0.10, 0.02, 0.68}, {0.062, 0.06, 0.17}, 0.03);      // quadriceps
      Ellipsoid({s * 0.0963, 0.01, 0.50}, {0.05, 0.05, 0.05}, 0.02);     // knee
      Ellipsoid({s * 0.0963, -0.025, 0.37}, {0.05, 0.055, 0.11}, 0.03);  // calf
      Cone({s * 0.0963, 0, 0.499}, {s * 0.0963, -0.0175, 0.07}, 0.048, 0.032, 0.02);
      // Foot: heel, arch, toes; the sole at z = 0.
      Ellipsoid({s * 0.0963, -0.03, 0.045}, {0.035, 0.045, 0.045}, 0.02);
      Cone({s * 0.0963, -0.02, 0.045}, {s * 0.105, 0.13, 0.028}, 0.04, 0.032, 0.02, 0.7);
      Ellipsoid({s * 0.105, 0.15, 0.022}, {0.045, 0.045, 0.022}, 0.02);
    }
  }

  std::vector<Primitive> prims_;
};

// ---------------------------------------------------------------------------------------------
// Parts: the rigid part of each template vertex by anatomical planes of the T-pose.

int VertexPart(const Vec3& x) {
  const double ax = std::abs(x.x());
  const bool left = x.x() < 0;
  if (x.z() > 1.30 && ax > 0.1925) {
    if (ax > 0.7735) return left ? kLeftHand : kRightHand;
    if (ax > 0.518) return left ? kLeftForearm : kRightForearm;
    return left ? kLeftUpperArm : kRightUpperArm;
  }
  if (ax < 0.12 && x.z() > 1.4315 + 0.5 * std::max(0.0, ax - 0.04)) return kHead;
  // Hip crease: from the crotch (x 0, z 0.83) rising to the side of the hip.
  if (x.z() < 0.83 + 0.6 * ax && x.z() < 0.95) {
    if (x.z() < 0.083) return left ? kLeftFoot : kRightFoot;
    if (x.z() < 0.499) return left ? kLeftShin : kRightShin;
    return left ? kLeftThigh : kRightThigh;
  }
  return x.z() < 1.1025 ? kPelvis : kChest;
}

// Smooth bump in [0, 1] around `centre` with per-axis widths.
double Bump(const Vec3& x, const Vec3& centre, const Vec3& width) {
  return std::exp(-(x - centre).cwiseQuotient(width).squaredNorm());
}

double Lerp(double a, double b, double t) { return a + (b - a) * std::clamp(t, 0.0, 1.0); }

// Piecewise-linear profile through (z_i, v_i), clamped at the ends.
double Profile(double z, const double* zs, const double* vs, int n) {
  if (z <= zs[0]) return vs[0];
  for (int i = 1; i < n; ++i)
    if (z <= zs[i]) return Lerp(vs[i - 1], vs[i], (z - zs[i - 1]) / (zs[i] - zs[i - 1]));
  return vs[n - 1];
}

// The subject's deformation of template points, one map per part (they agree at the joints).
class SubjectMap {
 public:
  SubjectMap(const BodyShapeFactors& f, const std::vector<Joint>& joints) : f_(f), j_(joints) {
    const double female = std::clamp(f.female, 0.0, 1.0);
    fl_ = f.stature * f.leg_length;
    ft_ = f.stature * f.torso_length;
    fh_ = 1.0 + 0.4 * (f.stature - 1.0);
    fa_ = f.stature * f.arm_length;
    hip_z_ = j_[kLeftThigh].rest_position.z();
    const double mass_w = std::pow(f.mass, 0.8), mass_d = f.mass;
    const double hip_w = f.hip_width * (1 + 0.05 * female) * f.hip_girth * mass_w;
    const double waist_w = f.waist_girth * (1 - 0.04 * female) * mass_w;
    const double chest_w = f.chest_girth * mass_w * (1 + 0.5 * (f.shoulder_width - 1));
    const double shoulder_w = f.shoulder_width * (1 - 0.05 * female);
    zs_[0] = 0.95;
    zs_[1] = 1.08;
    zs_[2] = 1.25;
    zs_[3] = 1.38;
    wx_[0] = hip_w;
    wx_[1] = waist_w;
    wx_[2] = chest_w;
    wx_[3] = shoulder_w;
    wy_[0] = f.hip_girth * (1 + 0.04 * female) * mass_d;
    wy_[1] = f.waist_girth * mass_d;
    wy_[2] = f.chest_girth * mass_d;
    wy_[3] = std::sqrt(mass_d);
    limb_ = std::pow(f.mass, 0.7) * f.muscle;
  }

  Vec3 Torso(const Vec3& x) const {
    const double z = x.z() <= hip_z_ ? x.z() * fl_ : hip_z_ * fl_ + (x.z() - hip_z_) * ft_;
    const double s = f_.stature;
    return {x.x() * s * Profile(x.z(), zs_, wx_, 4), x.y() * s * Profile(x.z(), zs_, wy_, 4), z};
  }
  Vec3 Head(const Vec3& x) const {
    const Vec3 n = j_[kHead].rest_position;
    return Torso(n) + fh_ * (x - n);
  }
  Vec3 Arm(const Vec3& x, int upper) const {
    const Vec3 s = j_[upper].rest_position;
    const Vec3 d = x - s;
    return Torso(s) + Vec3(d.x() * fa_, d.y() * limb_ * f_.stature, d.z() * limb_ * f_.stature);
  }
  Vec3 Hand(const Vec3& x, int upper) const {
    const Vec3 w = j_[upper + 2].rest_position;
    return Arm(w, upper) + f_.stature * (x - w);
  }
  Vec3 Leg(const Vec3& x, int thigh) const {
    const Vec3 h = j_[thigh].rest_position;
    const Vec3 d = x - h;
    const double g = limb_ * f_.stature;
    return Torso(h) + Vec3(d.x() * g, d.y() * g, d.z() * fl_);
  }
  Vec3 Foot(const Vec3& x, int thigh) const {
    const Vec3 a = j_[thigh + 2].rest_position;
    return Leg(a, thigh) + f_.stature * (x - a);
  }

  Vec3 Part(int part, const Vec3& x) const {
    switch (part) {
      case kPelvis:
      case kChest:
        return Torso(x);
      case kHead:
        return Head(x);
      case kLeftUpperArm:
      case kLeftForearm:
        return Arm(x, kLeftUpperArm);
      case kRightUpperArm:
      case kRightForearm:
        return Arm(x, kRightUpperArm);
      case kLeftHand:
        return Hand(x, kLeftUpperArm);
      case kRightHand:
        return Hand(x, kRightUpperArm);
      case kLeftThigh:
      case kLeftShin:
        return Leg(x, kLeftThigh);
      case kRightThigh:
      case kRightShin:
        return Leg(x, kRightThigh);
      case kLeftFoot:
        return Foot(x, kLeftThigh);
      case kRightFoot:
        return Foot(x, kRightThigh);
      default:
        return x;
    }
  }

 private:
  BodyShapeFactors f_;
  const std::vector<Joint>& j_;
  double fl_, ft_, fh_, fa_, hip_z_, limb_;
  double zs_[4], wx_[4], wy_[4];
};

double Clamp3(double x) { return std::clamp(x, -3.0, 3.0); }

}  // namespace

absl::Status ProceduralBodyOptions::Validate() const {
  if (pose_count < 1)
    return absl::InvalidArgumentError("ProceduralBodyOptions.pose_count must be >= 1");
  if (shape_subjects < 1)
    return absl::InvalidArgumentError("ProceduralBodyOptions.shape_subjects must be >= 1");
  if (target_vertices < 2000 || target_vertices > 200000)
    return absl::InvalidArgumentError(
        "ProceduralBodyOptions.target_vertices must be in [2000, 200000]");
  if (!(cell_size > 0 && cell_size <= 0.05))
    return absl::InvalidArgumentError(
        "ProceduralBodyOptions.cell_size must be in (0, 0.05] metres");
  return absl::OkStatus();
}

absl::StatusOr<ProceduralBodyGenerator> ProceduralBodyGenerator::Create(
    const ProceduralBodyOptions& options) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  ProceduralBodyGenerator g;
  g.options_ = options;
  const BodyField field;
  const auto field_fn = [&field](const Vec3& x) { return field(x); };
  Eigen::AlignedBox3d box = field.Box();
  box.min() -= Vec3::Constant(2 * options.cell_size);
  box.max() += Vec3::Constant(2 * options.cell_size);
  SCAPE_ASSIGN_OR_RETURN(TriMesh mesh, PolygonizeImplicit(field_fn, box, options.cell_size));
  CoreLog().debug("procedural body: polygonized {} vertices, {} faces", mesh.NumVertices(),
                mesh.NumFaces());
  // Remesh to the target size; the edge length of an equilateral mesh with #F ≈ 2·#V is
  // sqrt(2·A / (√3·#V)). One correction pass brings the count within a few percent.
  const auto project = [&field](const Vec3& x) { return field.Project(x); };
  // The remesher's 4/5–4/3 band leaves the mean edge near 0.93·L, hence the 1.07.
  double edge =
      1.07 * std::sqrt(2 * SurfaceArea(mesh) / (std::sqrt(3.0) * options.target_vertices));
  for (int pass = 0; pass < 3; ++pass) {
    RemeshOptions ro;
    ro.target_edge_length = edge;
    ro.iterations = pass == 0 ? 8 : 3;
    SCAPE_ASSIGN_OR_RETURN(mesh, IsotropicRemesh(mesh, ro, project));
    const double ratio = static_cast<double>(mesh.NumVertices()) / options.target_vertices;
    if (std::abs(ratio - 1) < 0.02) break;
    edge *= std::sqrt(ratio);
  }
  SCAPE_RETURN_IF_ERROR(CheckClosedManifold(mesh));

  Database& t = g.template_;
  t.name = "procedural";
  t.source = "scape procedural body generator (blended implicit primitives, remeshed)";
  t.joints = HumanJoints(kTemplateHeight);
  t.template_mesh = mesh;
  const int nv = mesh.NumVertices(), nf = mesh.NumFaces(), nj = kNumHumanParts;

  // Vertex parts, face parts by majority (ties: the first vertex's part).
  std::vector<int> vpart(nv);
  for (int v = 0; v < nv; ++v) vpart[v] = VertexPart(mesh.vertices.row(v).transpose());
  t.face_part.resize(nf);
  for (int k = 0; k < nf; ++k) {
    const int a = vpart[mesh.faces(k, 0)], b = vpart[mesh.faces(k, 1)], c = vpart[mesh.faces(k, 2)];
    t.face_part[k] = (b == c) ? b : a;
  }

  // Skin weights: one-hot vertex parts diffused over the surface (about 6 cm of blending), small
  // weights pruned, rows renormalized.
  const auto adj = VertexAdjacency(mesh.faces, nv);
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(nv, nj);
  for (int v = 0; v < nv; ++v) w(v, vpart[v]) = 1.0;
  Eigen::MatrixXd next(nv, nj);
  for (int it = 0; it < 30; ++it) {
    for (int v = 0; v < nv; ++v) {
      Eigen::RowVectorXd mean = Eigen::RowVectorXd::Zero(nj);
      for (int u : adj[v]) mean += w.row(u);
      next.row(v) = 0.5 * w.row(v) + 0.5 * mean / static_cast<double>(adj[v].size());
    }
    w.swap(next);
  }
  std::vector<Eigen::Triplet<double>> trip;
  g.weights_.resize(nv, nj);
  for (int v = 0; v < nv; ++v) {
    for (int j = 0; j < nj; ++j)
      if (w(v, j) < 0.01) w(v, j) = 0;
    w.row(v) /= w.row(v).sum();
    g.weights_.row(v) = w.row(v);
    for (int j = 0; j < nj; ++j)
      if (w(v, j) > 0) trip.emplace_back(v, j, w(v, j));
  }
  t.skin_weights.resize(nv, nj);
  t.skin_weights.setFromTriplets(trip.begin(), trip.end());
  g.normals_ = VertexNormals(mesh);

  // Pose displacement fields (profiles on the template, amplitudes in metres).
  const Skeleton skel = *Skeleton::Create(t.joints);
  const auto dof = [&skel](int joint, int k) { return skel.DofOffset(joint) + k; };
  for (int s = 0; s < 2; ++s) {
    const double x = s == 0 ? -1.0 : 1.0;
    const int upper = s == 0 ? kLeftUpperArm : kRightUpperArm;
    const int thigh = s == 0 ? kLeftThigh : kRightThigh;
    PoseField biceps{dof(upper + 1, 0), x, 0.014, 1, Eigen::VectorXd(nv)};
    PoseField deltoid{dof(upper, 1), -x, 0.010, 1, Eigen::VectorXd(nv)};
    PoseField knee{dof(thigh + 1, 0), -1.0, 0.012, 2, Eigen::VectorXd(nv)};
    PoseField glute{dof(thigh, 0), 1.0, 0.010, 1, Eigen::VectorXd(nv)};
    PoseField elbow{dof(upper + 1, 0), x, 0.008, 2, Eigen::VectorXd(nv)};
    for (int v = 0; v < nv; ++v) {
      const Vec3 p = mesh.vertices.row(v).transpose();
      const Vec3 n = g.normals_.row(v).transpose();
      biceps.profile[v] =
          Bump(p, {x * 0.35, 0.04, 1.40}, {0.08, 0.05, 0.04}) * std::max(0.0, n.y()) * w(v, upper);
      deltoid.profile[v] = Bump(p, {x * 0.21, 0.0, 1.43}, {0.06, 0.06, 0.05}) * w(v, upper);
      knee.profile[v] =
          Bump(p, {x * 0.0963, -0.04, 0.50}, {0.06, 0.05, 0.09}) * std::max(0.0, -n.y());
      glute.profile[v] =
          Bump(p, {x * 0.075, -0.11, 0.90}, {0.08, 0.06, 0.08}) * std::max(0.0, -n.y());
      elbow.profile[v] =
          Bump(p, {x * 0.518, 0.0, 1.40}, {0.05, 0.06, 0.06}) * std::max(0.0, -n.y());
    }
    for (PoseField* f : {&biceps, &deltoid, &knee, &glute, &elbow}) g.pose_fields_.push_back(*f);
  }
  g.breast_profile_.resize(nv);
  g.belly_profile_.resize(nv);
  for (int v = 0; v < nv; ++v) {
    const Vec3 p = mesh.vertices.row(v).transpose();
    const double front = std::max(0.0, g.normals_(v, 1));
    g.breast_profile_[v] = (Bump(p, {-0.085, 0.09, 1.25}, {0.06, 0.08, 0.06}) +
                            Bump(p, {0.085, 0.09, 1.25}, {0.06, 0.08, 0.06})) *
                           front;
    g.belly_profile_[v] = Bump(p, {0, 0.1, 1.04}, {0.11, 0.1, 0.1}) * front;
  }
  SCAPE_RETURN_IF_ERROR(Skeleton::Create(t.joints).status());
  return g;
}

BodyShapeFactors ProceduralBodyGenerator::SampleFactors(std::mt19937_64& rng) const {
  std::normal_distribution<double> n01;
  std::uniform_real_distribution<double> u01;
  const auto n = [&] { return Clamp3(n01(rng)); };
  BodyShapeFactors f;
  const bool female = u01(rng) < 0.5;
  f.female = std::clamp(female ? 1.0 - std::abs(0.15 * n()) : std::abs(0.15 * n()), 0.0, 1.0);
  // Stature: men 1.76 ± 0.07 m, women 1.63 ± 0.065 m.
  f.stature = (female ? 1.63 + 0.065 * n() : 1.76 + 0.07 * n()) / kTemplateHeight;
  f.mass = std::exp(0.09 * n());
  f.shoulder_width = 1.0 + 0.04 * n();
  f.hip_width = 1.0 + 0.04 * n();
  f.arm_length = 1.0 + 0.025 * n();
  f.leg_length = 1.0 + 0.025 * n();
  f.torso_length = 1.0 + 0.025 * n();
  f.chest_girth = std::pow(f.mass, 0.5) * (1.0 + 0.04 * n());
  f.waist_girth = std::pow(f.mass, 1.2) * (1.0 + 0.05 * n());
  f.hip_girth = std::pow(f.mass, 0.6) * (1.0 + 0.04 * n());
  f.muscle = (female ? 0.95 : 1.02) * (1.0 + 0.05 * n());
  return f;
}

ProceduralSubject ProceduralBodyGenerator::MakeSubject(const BodyShapeFactors& f) const {
  const Database& t = template_;
  const int nv = t.template_mesh.NumVertices(), nj = static_cast<int>(t.joints.size());
  ProceduralSubject s;
  s.factors = f;
  const SubjectMap map(f, t.joints);
  const double female = std::clamp(f.female, 0.0, 1.0);
  // Breasts grow with the female factor and mass, the belly with mass above the template's.
  const double breast = 0.035 * female * std::pow(f.mass, 1.5) + 0.006 * (f.mass - 1.0);
  const double belly = 0.06 * std::max(0.0, f.waist_girth - 1.0);
  s.rest.resize(nv, 3);
  for (int v = 0; v < nv; ++v) {
    const Vec3 x = t.template_mesh.vertices.row(v).transpose() +
                   (breast * breast_profile_[v] + belly * belly_profile_[v]) * Vec3::UnitY();
    Vec3 y = Vec3::Zero();
    for (int j = 0; j < nj; ++j)
      if (weights_(v, j) > 0) y += weights_(v, j) * map.Part(j, x);
    s.rest.row(v) = y.transpose();
  }
  s.joints = t.joints;
  for (int j = 0; j < nj; ++j) s.joints[j].rest_position = map.Part(j, t.joints[j].rest_position);
  return s;
}

Vertices ProceduralBodyGenerator::Pose(const ProceduralSubject& subject,
                                       const BodyParams& params) const {
  const int nv = static_cast<int>(subject.rest.rows()),
            nj = static_cast<int>(subject.joints.size());
  const Skeleton skel = *Skeleton::Create(subject.joints);
  const SkeletonPose pose = skel.Pose(params);
  // Displacements in the rest pose, along the template normals, scaled with stature.
  Vertices rest = subject.rest;
  const double scale = subject.factors.stature;
  for (const PoseField& f : pose_fields_) {
    const double theta = f.sign * params.body_pose[f.dof];
    if (theta <= 0) continue;
    const double response = std::pow(theta / (kPi / 2), f.power);
    for (int v = 0; v < nv; ++v)
      if (f.profile[v] > 1e-4)
        rest.row(v) += (scale * f.amplitude * response * f.profile[v]) * normals_.row(v);
  }
  // Volume kept at bent joints: flesh in a joint's blend region pushed out with the bend angle.
  for (int j = 1; j < nj; ++j) {
    const double angle = MatrixToAxisAngle(pose.local_rotations[j]).norm();
    if (angle < 1e-6) continue;
    const int p = skel.joint(j).parent;
    const double amp = 0.01 * scale * std::pow(std::sin(angle / 2), 2);
    for (int v = 0; v < nv; ++v) {
      const double blend = 4 * weights_(v, j) * weights_(v, p);
      if (blend > 1e-3) rest.row(v) += (amp * blend) * normals_.row(v);
    }
  }
  // Linear blend skinning: part j maps x to R_j (x − J_j) + J_j'.
  std::vector<Eigen::Matrix3d> rot(nj);
  std::vector<Vec3> off(nj);
  for (int j = 0; j < nj; ++j) {
    rot[j] = pose.world_rotations[j];
    off[j] = pose.joint_positions.row(j).transpose() - rot[j] * subject.joints[j].rest_position;
  }
  Vertices out(nv, 3);
  for (int v = 0; v < nv; ++v) {
    const Vec3 x = rest.row(v).transpose();
    Vec3 y = Vec3::Zero();
    for (int j = 0; j < nj; ++j)
      if (weights_(v, j) > 0) y += weights_(v, j) * (rot[j] * x + off[j]);
    out.row(v) = y.transpose();
  }
  return out;
}

BodyParams ProceduralBodyGenerator::SamplePose(int index, std::mt19937_64& rng) const {
  const Skeleton skel = *Skeleton::Create(template_.joints);
  BodyParams p;
  p.body_pose = Eigen::VectorXd::Zero(skel.NumPoseDofs());
  const auto set = [&](int joint, int k, double degrees) {
    p.body_pose[skel.DofOffset(joint) + k] = degrees * kPi / 180.0;
  };
  constexpr double kSide[2] = {-1.0, 1.0};
  const int kind = index / 10, i = index % 10;
  const double t = i / 9.0;  // 0 .. 1 within a family
  switch (kind) {
    case 0:  // arm raises and lowers in the frontal plane, alternating sides and both
      for (int s = 0; s < 2; ++s) {
        if (i % 3 == s) continue;
        set(s == 0 ? kLeftUpperArm : kRightUpperArm, 1, kSide[s] * (-80 + 160 * t));
      }
      break;
    case 1:  // elbow bends with forearm twist, arms forward
      for (int s = 0; s < 2; ++s) {
        const int upper = s == 0 ? kLeftUpperArm : kRightUpperArm;
        set(upper + 1, 0, kSide[s] * 140 * (s == 0 ? t : 1 - t));
        set(upper + 1, 1, 60 * (t - 0.5));
        set(upper, 2, kSide[s] * 40 * t);
      }
      break;
    case 2:  // leg raises and knee bends
      for (int s = 0; s < 2; ++s) {
        const int thigh = s == 0 ? kLeftThigh : kRightThigh;
        const double u = s == 0 ? t : 1 - t;
        set(thigh, 0, 100 * u);
        set(thigh + 1, 0, -130 * u);
        set(thigh + 2, 0, 20 * (u - 0.5));
      }
      break;
    case 3:  // twists and bends of the torso, head and shoulders
      set(kChest, 2, 40 * (2 * t - 1));
      set(kChest, 0, 30 * std::sin(6 * t) - 15);
      set(kChest, 1, 25 * std::cos(5 * t));
      set(kHead, 2, -60 * (2 * t - 1));
      set(kHead, 0, 30 * std::sin(7 * t));
      set(kLeftUpperArm, 2, 60 * (2 * t - 1));
      set(kRightUpperArm, 2, -60 * (2 * t - 1));
      set(kLeftUpperArm, 0, 70 * std::sin(4 * t));
      break;
    case 4:    // walking: one gait cycle in 10 phases
    case 5: {  // (a second cycle with arms lowered and a longer stride)
      const double phase = 2 * kPi * t;
      const double stride = kind == 4 ? 1.0 : 1.4;
      for (int s = 0; s < 2; ++s) {
        const double ph = phase + s * kPi;
        const int thigh = s == 0 ? kLeftThigh : kRightThigh;
        const int upper = s == 0 ? kLeftUpperArm : kRightUpperArm;
        set(thigh, 0, stride * 25 * std::sin(ph));
        set(thigh + 1, 0, -stride * 30 * (1 + std::cos(ph)));
        set(thigh + 2, 0, 10 * std::sin(ph));
        set(upper, 1, kSide[s] * (kind == 4 ? 70 : 80));  // arms lowered
        set(upper, 0, -stride * 25 * std::sin(ph));
        set(upper + 1, 0, kSide[s] * 20 * (1 + std::sin(ph)));
      }
      set(kChest, 2, 8 * std::sin(phase));
      break;
    }
    case 6:  // crouching from standing to a deep squat
      for (int s = 0; s < 2; ++s) {
        const int thigh = s == 0 ? kLeftThigh : kRightThigh;
        set(thigh, 0, 110 * t);
        set(thigh, 2, kSide[s] * 10 * t);
        set(thigh + 1, 0, -140 * t);
        set(thigh + 2, 0, 25 * t);
        set(s == 0 ? kLeftUpperArm : kRightUpperArm, 2, kSide[s] * 70 * t);
      }
      set(kChest, 0, -40 * t);  // leaning forward
      break;
    default: {  // random poses within 70% of the limits, around the middle of each range
      std::uniform_real_distribution<double> u(-1.0, 1.0);
      for (int d = 0; d < skel.NumPoseDofs(); ++d) {
        int joint = 1;
        while (joint + 1 < skel.NumJoints() && skel.DofOffset(joint + 1) <= d) ++joint;
        const JointDof& dof = skel.joint(joint).dofs[d - skel.DofOffset(joint)];
        const double mid = 0.5 * (dof.min_angle + dof.max_angle);
        const double half = 0.5 * (dof.max_angle - dof.min_angle);
        p.body_pose[d] = mid + 0.7 * half * u(rng);
      }
      break;
    }
  }
  skel.ClampToLimits(&p.body_pose);
  return p;
}

absl::StatusOr<Database> MakeProceduralDatabase(const ProceduralBodyOptions& options) {
  SCAPE_ASSIGN_OR_RETURN(ProceduralBodyGenerator gen, ProceduralBodyGenerator::Create(options));
  Database db = gen.Template();
  std::mt19937_64 rng(options.seed);
  const ProceduralSubject base = gen.MakeSubject(BodyShapeFactors{});
  for (int i = 0; i < options.pose_count; ++i) {
    DatabaseMesh m;
    m.params = gen.SamplePose(i, rng);
    m.vertices = gen.Pose(base, *m.params);
    m.subject = "template";
    m.pose = absl::StrCat("pose_", i);
    m.file = absl::StrFormat("pose/%04d.ply", i);
    m.set = DatabaseSet::kPose;
    db.meshes.push_back(std::move(m));
  }
  TriMesh mesh;
  mesh.faces = db.template_mesh.faces;
  for (int i = 0; i < options.shape_subjects; ++i) {
    const ProceduralSubject s = gen.MakeSubject(gen.SampleFactors(rng));
    DatabaseMesh m;
    m.vertices = s.rest;
    m.subject = absl::StrFormat("subject_%04d", i);
    m.pose = "rest";
    m.file = absl::StrFormat("shape/%04d.ply", i);
    m.set = DatabaseSet::kShape;
    mesh.vertices = s.rest;
    const double volume = SignedVolume(mesh);
    m.measurements["height"] = s.rest.col(2).maxCoeff() - s.rest.col(2).minCoeff();
    m.measurements["volume"] = volume;
    m.measurements["mass"] = 1010.0 * volume;
    db.meshes.push_back(std::move(m));
  }
  SCAPE_RETURN_IF_ERROR(db.Validate());
  return db;
}

}  // namespace scape
