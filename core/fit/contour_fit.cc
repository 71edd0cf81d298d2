#include "core/fit/contour_fit.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include <Eigen/Dense>

#include "absl/strings/str_cat.h"
#include "core/body/rotation.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

// What the energy needs of the model besides the template's edges: the parts each vertex follows
// (a part is its joint's index).
struct Topology {
  static constexpr int kParts = 3;  // parts a vertex follows at most
  std::vector<std::array<int, kParts>> vertex_parts;  // −1 where unused
  std::vector<std::array<float, kParts>> vertex_weights;
};

Topology BuildTopology(const ScapeModel& model) {
  Topology t;
  const Faces& faces = model.template_mesh.faces;
  const int nv = model.NumVertices(), nf = model.NumFaces();
  // Each vertex follows the parts of its faces, weighted by how many of them.
  std::vector<std::vector<std::pair<int, int>>> counts(nv);  // (part, faces)
  for (int f = 0; f < nf; ++f)
    for (int e = 0; e < 3; ++e) {
      auto& c = counts[faces(f, e)];
      const int p = model.face_part[f];
      auto it = std::find_if(c.begin(), c.end(), [p](const auto& x) { return x.first == p; });
      if (it == c.end()) {
        c.emplace_back(p, 1);
      } else {
        ++it->second;
      }
    }
  t.vertex_parts.assign(nv, {-1, -1, -1});
  t.vertex_weights.assign(nv, {0.f, 0.f, 0.f});
  for (int v = 0; v < nv; ++v) {
    auto& c = counts[v];
    std::sort(c.begin(), c.end(), [](const auto& x, const auto& y) { return x.second > y.second; });
    int total = 0;
    for (int k = 0; k < std::min<int>(Topology::kParts, c.size()); ++k) total += c[k].second;
    for (int k = 0; k < std::min<int>(Topology::kParts, c.size()); ++k) {
      t.vertex_parts[v][k] = c[k].first;
      t.vertex_weights[v][k] = static_cast<float>(c[k].second) / total;
    }
  }
  return t;
}

// One residual: a body outline vertex in a view and how the residual moves with its projection.
struct Residual {
  int view = 0;
  int vertex = 0;
  float r = 0;          // pixels
  Eigen::Vector2f g;    // ∂r/∂(u, v)
  double weight = 0;    // of r² in the Gauss–Newton energy (Huber's and the normalization)
};

// The energy of one search vector: the body, its residuals and the energy.
struct State {
  Eigen::VectorXd x;
  BodyMesh body;
  // Per view: the body's outline vertices (see the top of the file), from a rendering of this
  // state's body or, for a skinned state, of its base's.
  std::vector<std::vector<int>> outline;
  std::vector<Residual> residuals;
  double image = 0;  // the image terms
  double energy = 0;  // image + prior
};

// Huber's ρ of a residual capped at `cap` and the IRLS weight of r² (0 past the cap).
void Huber(double r, double delta, double cap, double* rho, double* weight) {
  const double a = std::min(std::abs(r), cap);
  *rho = a <= delta ? a * a : 2 * delta * a - delta * delta;
  *weight = std::abs(r) >= cap ? 0.0 : a <= delta ? 1.0 : delta / a;
}

class ContourEnergy {
 public:
  ContourEnergy(const HypothesisEvaluator& evaluator, const ParameterLayout& layout,
                const DiagonalPrior& prior, double prior_weight, const ContourFitOptions& options,
                ForkJoinTeam* team)
      : evaluator_(evaluator),
        model_(evaluator.synthesizer().model()),
        layout_(layout),
        prior_(prior),
        prior_weight_(prior_weight),
        options_(options),
        team_(team),
        topology_(BuildTopology(model_)),
        cameras_(evaluator.OutlineCameras()),
        outlines_(evaluator.Outlines()) {
    masks_.resize(cameras_.size());
  }

  int64_t syntheses() const { return syntheses_; }

  // The state at x with the synthesized body.
  absl::Status Evaluate(const Eigen::VectorXd& x, State* s);
  // The state at x with `base`'s body moved as the Jacobian models it: each part's rigid motion
  // from base.x to x about the joints of base's body, blended by the vertex weights, plus the
  // shape's columns times the change of the betas; its outline vertices are base's (no
  // rendering).
  absl::Status EvaluateSkinned(const State& base, const std::vector<int>& free,
                               const std::vector<Vertices>& shape, const Eigen::VectorXd& x,
                               State* s);
  // The shape's columns at a synthesized state: for each free beta (in `free`'s order), the
  // derivative of the vertices (one-sided differences); empty entries for other dimensions.
  absl::Status ShapeColumns(const State& s, const std::vector<int>& free,
                            std::vector<Vertices>* shape);
  // The Gauss–Newton normal equations of the state over `free`: H (J'WJ plus the prior's) and
  // the gradient b of the energy.
  void Normal(const State& s, const std::vector<int>& free, const std::vector<Vertices>& shape,
              Eigen::MatrixXd* h, Eigen::VectorXd* b);

 private:
  // Residuals and energy of a state whose body is set; its outline vertices from renderings of
  // its body when `outline` is null, else these.
  absl::Status Score(State* s, const std::vector<std::vector<int>>* outline);
  // View v's outline vertices of the body whose face planes and masks_[v] were just drawn.
  void OutlineVertices(int v, const State& s, std::vector<int>* out);
  void ViewResiduals(int v, const State& s, std::vector<Residual>* out, double* image);

  const HypothesisEvaluator& evaluator_;
  const ScapeModel& model_;
  const ParameterLayout& layout_;
  const DiagonalPrior& prior_;
  const double prior_weight_;
  const ContourFitOptions& options_;
  ForkJoinTeam* const team_;
  const Topology topology_;
  const std::vector<Camera>& cameras_;
  const std::vector<ObservedOutline>& outlines_;
  std::vector<cv::Mat> masks_;  // rendered silhouettes, one per view
  // Per face of the body last rendered: its (unnormalized) normal and the offset n·a of its
  // plane, world.
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> face_normals_;
  Eigen::VectorXd face_offsets_;
  int64_t syntheses_ = 0;
};

void ContourEnergy::OutlineVertices(int v, const State& s, std::vector<int>* out) {
  const Camera& cam = cameras_[v];
  const cv::Mat& mask = masks_[v];
  const Vertices& x = s.body.vertices;
  const int nv = static_cast<int>(x.rows()), nf = static_cast<int>(face_offsets_.size());
  const Eigen::Vector3d centre = cam.Center();
  thread_local std::vector<uint8_t> facing, rim;
  thread_local Eigen::VectorXd depths;
  facing.resize(nf);
  for (int f = 0; f < nf; ++f) facing[f] = face_normals_.row(f).dot(centre) > face_offsets_[f];
  rim.assign(nv, 0);
  for (const EdgeFaces& e : evaluator_.edges())
    if (e.f1 < 0 || facing[e.f0] != facing[e.f1]) rim[e.v0] = rim[e.v1] = 1;
  // Contour vertices on the rendered silhouette's boundary: foreground and background both in
  // the 3×3 pixels around their projection.
  thread_local std::vector<int> rim_list;
  thread_local Vertices rim_points;
  rim_list.clear();
  for (int i = 0; i < nv; ++i)
    if (rim[i]) rim_list.push_back(i);
  rim_points.resize(static_cast<Eigen::Index>(rim_list.size()), 3);
  for (size_t k = 0; k < rim_list.size(); ++k) rim_points.row(k) = x.row(rim_list[k]);
  thread_local Pixels rim_pixels;
  ProjectPoints(cam, rim_points, &rim_pixels, &depths);
  out->clear();
  for (size_t k = 0; k < rim_list.size(); ++k) {
    if (depths[k] <= kMinRenderDepth) continue;
    const int c = static_cast<int>(std::lround(rim_pixels(k, 0)));
    const int r = static_cast<int>(std::lround(rim_pixels(k, 1)));
    if (c < 1 || r < 1 || c >= mask.cols - 1 || r >= mask.rows - 1) continue;
    int fg = 0;
    for (int dr = -1; dr <= 1; ++dr) {
      const uint8_t* m = mask.ptr<uint8_t>(r + dr) + c;
      fg += (m[-1] != 0) + (m[0] != 0) + (m[1] != 0);
    }
    if (fg > 0 && fg < 9) out->push_back(rim_list[k]);
  }
}

void ContourEnergy::ViewResiduals(int v, const State& s, std::vector<Residual>* out,
                                  double* image) {
  const Camera& cam = cameras_[v];
  const ObservedOutline& outline = outlines_[v];
  const std::vector<int>& held = s.outline[v];
  const int nv = static_cast<int>(s.body.vertices.rows());
  // `pixels` holds every vertex's projection, set for the outline vertices only; a held outline
  // vertex that a step moved behind the camera drops out.
  thread_local Pixels pixels, outline_pixels;
  thread_local Vertices outline_points;
  thread_local Eigen::VectorXd depths;
  thread_local std::vector<int> outline_vertices;
  outline_points.resize(static_cast<Eigen::Index>(held.size()), 3);
  for (size_t k = 0; k < held.size(); ++k) outline_points.row(k) = s.body.vertices.row(held[k]);
  ProjectPoints(cam, outline_points, &outline_pixels, &depths);
  pixels.resize(nv, 2);
  outline_vertices.clear();
  for (size_t k = 0; k < held.size(); ++k) {
    if (depths[k] <= kMinRenderDepth) continue;
    pixels.row(held[k]) = outline_pixels.row(k);
    outline_vertices.push_back(held[k]);
  }
  // Eq. 5's share of this view: its outline's length over its pixels, a quarter (see the header).
  const double views = static_cast<double>(cameras_.size());
  const double scale = static_cast<double>(std::max<size_t>(outline.points.size(), 1)) /
                       (static_cast<double>(cam.width) * cam.height) / 4.0 / views;
  const double delta = options_.huber_px, cap = options_.max_distance_px;
  double e = 0;
  // The body onto the image.
  if (!outline_vertices.empty()) {
    const double c = scale * options_.a / static_cast<double>(outline_vertices.size());
    for (const int i : outline_vertices) {
      Residual res;
      res.view = v;
      res.vertex = i;
      res.r = SampleSdf(outline.sdf, static_cast<float>(pixels(i, 0)),
                        static_cast<float>(pixels(i, 1)), &res.g);
      double rho, w;
      Huber(res.r, delta, cap, &rho, &w);
      e += c * rho;
      res.weight = c * w;
      if (res.weight > 0) out->push_back(res);
    }
  } else {
    double rho, w;
    Huber(cap, delta, cap, &rho, &w);
    e += scale * options_.a * rho;
  }
  // The image onto the body: each outline point to the nearest body outline vertex, along its
  // normal.
  if (!outline.points.empty()) {
    const double c = scale * (1 - options_.a) / static_cast<double>(outline.points.size());
    const double cap2 = cap * cap;
    // The outline vertices bucketed in cells of kCell pixels, searched ring by ring around each
    // outline point until no closer one can be in the next ring.
    constexpr int kCell = 4;
    const int gw = cam.width / kCell + 1, gh = cam.height / kCell + 1;
    thread_local std::vector<int> cell_start, cell_items;
    cell_start.assign(static_cast<size_t>(gw) * gh + 1, 0);
    auto cell_of = [&](int i) {
      const int cx = std::clamp(static_cast<int>(pixels(i, 0)) / kCell, 0, gw - 1);
      const int cy = std::clamp(static_cast<int>(pixels(i, 1)) / kCell, 0, gh - 1);
      return cy * gw + cx;
    };
    for (const int i : outline_vertices) ++cell_start[cell_of(i) + 1];
    for (size_t k = 1; k < cell_start.size(); ++k) cell_start[k] += cell_start[k - 1];
    cell_items.resize(outline_vertices.size());
    {
      thread_local std::vector<int> fill;
      fill.assign(cell_start.begin(), cell_start.end() - 1);
      for (const int i : outline_vertices) cell_items[fill[cell_of(i)]++] = i;
    }
    const int max_ring = static_cast<int>(std::ceil(cap / kCell)) + 1;
    for (size_t q = 0; q < outline.points.size(); ++q) {
      const Eigen::Vector2f& p = outline.points[q];
      const int px = std::clamp(static_cast<int>(p.x()) / kCell, 0, gw - 1);
      const int py = std::clamp(static_cast<int>(p.y()) / kCell, 0, gh - 1);
      int best = -1;
      double best_d2 = cap2;
      for (int ring = 0; ring <= max_ring; ++ring) {
        // Every point of ring r is at least (r − 1)·kCell pixels away.
        const double reach = std::max(0, ring - 1) * static_cast<double>(kCell);
        if (reach * reach >= best_d2) break;
        for (int cy = py - ring; cy <= py + ring; ++cy) {
          if (cy < 0 || cy >= gh) continue;
          const bool edge_row = cy == py - ring || cy == py + ring;
          for (int cx = px - ring; cx <= px + ring; cx += edge_row ? 1 : 2 * ring) {
            if (cx >= 0 && cx < gw) {
              const int cell = cy * gw + cx;
              for (int k = cell_start[cell]; k < cell_start[cell + 1]; ++k) {
                const int i = cell_items[k];
                const double du = pixels(i, 0) - p.x(), dv = pixels(i, 1) - p.y();
                const double d2 = du * du + dv * dv;
                if (d2 < best_d2) {
                  best_d2 = d2;
                  best = i;
                }
              }
            }
            if (ring == 0) break;
          }
        }
      }
      double rho, w;
      if (best < 0) {
        Huber(cap, delta, cap, &rho, &w);
        e += c * rho;
        continue;
      }
      const Eigen::Vector2f& n = outline.normals[q];
      Residual res;
      res.view = v;
      res.vertex = best;
      res.r = n.x() * static_cast<float>(pixels(best, 0) - p.x()) +
              n.y() * static_cast<float>(pixels(best, 1) - p.y());
      res.g = n;
      Huber(res.r, delta, cap, &rho, &w);
      e += c * rho;
      res.weight = c * w;
      if (res.weight > 0) out->push_back(res);
    }
  }
  *image = e;
}

absl::Status ContourEnergy::Evaluate(const Eigen::VectorXd& x, State* s) {
  s->x = x;
  SCAPE_RETURN_IF_ERROR(evaluator_.synthesizer().Synthesize(layout_.FromVector(x), &s->body));
  ++syntheses_;
  return Score(s, nullptr);
}

absl::Status ContourEnergy::EvaluateSkinned(const State& base, const std::vector<int>& free,
                                            const std::vector<Vertices>& shape,
                                            const Eigen::VectorXd& x, State* s) {
  const Skeleton& skel = model_.skeleton;
  const int nj = skel.NumJoints();
  const SkeletonPose from = skel.Pose(layout_.FromVector(base.x));
  const SkeletonPose to = skel.Pose(layout_.FromVector(x));
  // Each part's motion X ↦ M·X + t.
  std::vector<Eigen::Matrix3d> m(nj);
  std::vector<Eigen::Vector3d> t(nj);
  s->body.joints.resize(nj, 3);
  for (int j = 0; j < nj; ++j) {
    const Eigen::Vector3d j0 = base.body.joints.row(j).transpose();
    if (j == 0) {
      m[0] = to.world_rotations[0] * from.world_rotations[0].transpose();
      const Eigen::Vector3d c0 = from.joint_positions.row(0).transpose();
      t[0] = to.joint_positions.row(0).transpose() - m[0] * c0;
      s->body.joints.row(0) = (m[0] * j0 + t[0]).transpose();
      continue;
    }
    const int p = skel.joint(j).parent;
    // The change of the joint's local rotation, turned into the world at base.x, about j0.
    const Eigen::Matrix3d& rp = from.world_rotations[p];
    const Eigen::Matrix3d q = rp * to.local_rotations[j] * from.local_rotations[j].transpose() *
                              rp.transpose();
    m[j] = m[p] * q;
    t[j] = m[p] * (j0 - q * j0) + t[p];
    s->body.joints.row(j) = (m[p] * j0 + t[p]).transpose();
  }
  const Vertices& x0 = base.body.vertices;
  const int nv = static_cast<int>(x0.rows());
  s->body.vertices.resize(nv, 3);
  for (int i = 0; i < nv; ++i) {
    const Eigen::Vector3d v = x0.row(i).transpose();
    Eigen::Vector3d out = Eigen::Vector3d::Zero();
    const auto& parts = topology_.vertex_parts[i];
    const auto& weights = topology_.vertex_weights[i];
    for (int k = 0; k < Topology::kParts && parts[k] >= 0; ++k)
      out += weights[k] * (m[parts[k]] * v + t[parts[k]]);
    s->body.vertices.row(i) = out.transpose();
  }
  for (size_t k = 0; k < free.size(); ++k)
    if (shape[k].rows() == nv) s->body.vertices += (x[free[k]] - base.x[free[k]]) * shape[k];
  s->x = x;
  return Score(s, &base.outline);
}

absl::Status ContourEnergy::Score(State* s, const std::vector<std::vector<int>>* outline) {
  const int views = static_cast<int>(cameras_.size());
  if (outline != nullptr) {
    s->outline = *outline;
  } else {
    const Vertices& xv = s->body.vertices;
    const Faces& faces = model_.template_mesh.faces;
    face_normals_.resize(faces.rows(), 3);
    face_offsets_.resize(faces.rows());
    for (Eigen::Index f = 0; f < faces.rows(); ++f) {
      const Eigen::Vector3d a = xv.row(faces(f, 0)), b = xv.row(faces(f, 1)),
                            c = xv.row(faces(f, 2));
      const Eigen::Vector3d n = (b - a).cross(c - a);
      face_normals_.row(f) = n.transpose();
      face_offsets_[f] = n.dot(a);
    }
    s->outline.resize(views);
  }
  std::vector<std::vector<Residual>> per_view(views);
  std::vector<double> image(views, 0.0);
  std::vector<absl::Status> status(views);
  // The silhouettes decide which contour vertices lie on the outline, so they are drawn from the
  // same mesh: a coarser one's outline strays from the full mesh's by a pixel or more (hands,
  // feet), which drops contour vertices that are on it and keeps ones that are not.
  const int workers = std::min(team_->size(), views);
  team_->Run(workers, [&](int w) {
    for (int v = w; v < views; v += workers) {
      if (outline == nullptr) {
        std::vector<cv::Mat> one(1);
        one[0] = masks_[v];
        status[v] = evaluator_.renderer()->Render(s->body.vertices, model_.template_mesh.faces,
                                                  {cameras_[v]}, &one);
        if (!status[v].ok()) continue;
        masks_[v] = one[0];
        OutlineVertices(v, *s, &s->outline[v]);
      }
      ViewResiduals(v, *s, &per_view[v], &image[v]);
    }
  });
  for (const absl::Status& st : status) SCAPE_RETURN_IF_ERROR(st);
  s->residuals.clear();
  s->image = 0;
  for (int v = 0; v < views; ++v) {
    s->residuals.insert(s->residuals.end(), per_view[v].begin(), per_view[v].end());
    s->image += image[v];
  }
  const Eigen::VectorXd d = s->x - prior_.centre;
  s->energy = s->image + prior_weight_ * 0.5 * (prior_.hessian.array() * d.array().square()).sum();
  return absl::OkStatus();
}

// ω with [ω]× ≈ (M₊ − M₋)/(2h), M± = R(θ ± h)·R(θ)ᵀ: the world axis (and rate) a parameter turns
// about.
Eigen::Vector3d AngularRate(const Eigen::Matrix3d& plus, const Eigen::Matrix3d& minus,
                            const Eigen::Matrix3d& at, double h) {
  const Eigen::Matrix3d s = (plus - minus) * at.transpose() / (2 * h);
  return Eigen::Vector3d(s(2, 1) - s(1, 2), s(0, 2) - s(2, 0), s(1, 0) - s(0, 1)) / 2;
}

void ContourEnergy::Normal(const State& s, const std::vector<int>& free,
                           const std::vector<Vertices>& shape, Eigen::MatrixXd* h,
                           Eigen::VectorXd* b) {
  const int n = static_cast<int>(free.size());
  const int nd = layout_.num_dofs;
  const Skeleton& skel = model_.skeleton;
  const BodyParams params = layout_.FromVector(s.x);
  const SkeletonPose pose = skel.Pose(params);
  // Per free dimension: its kind, its axis ω (rotations; world) and pivot, or the shape's
  // displaced mesh.
  enum Kind { kTransl, kOrient, kDof, kBeta };
  struct Column {
    Kind kind;
    int index = 0;  // transl/orient axis, the DOF's joint, or the beta
    Eigen::Vector3d omega = Eigen::Vector3d::Zero(), pivot = Eigen::Vector3d::Zero();
  };
  std::vector<Column> cols(n);
  constexpr double kAngleStep = 1e-4;
  for (int k = 0; k < n; ++k) {
    const int i = free[k];
    Column& c = cols[k];
    if (i < 3) {
      c.kind = kTransl;
      c.index = i;
    } else if (i < 6) {
      c.kind = kOrient;
      c.index = 0;
      Eigen::Vector3d gp = params.global_orient, gm = gp;
      gp[i - 3] += kAngleStep;
      gm[i - 3] -= kAngleStep;
      c.omega = AngularRate(AxisAngleToMatrix(gp), AxisAngleToMatrix(gm),
                            pose.world_rotations[0], kAngleStep);
      c.pivot = pose.joint_positions.row(0).transpose();
    } else if (i < 6 + nd) {
      c.kind = kDof;
      const int dof = i - 6;
      int j = 1;
      while (j + 1 < skel.NumJoints() &&
             skel.DofOffset(j) + static_cast<int>(skel.joint(j).dofs.size()) <= dof)
        ++j;
      c.index = j;
      Eigen::VectorXd pp = params.body_pose, pm = pp;
      pp[dof] += kAngleStep;
      pm[dof] -= kAngleStep;
      const Eigen::Matrix3d& parent = pose.world_rotations[skel.joint(j).parent];
      c.omega = AngularRate(parent * skel.LocalRotation(j, pp), parent * skel.LocalRotation(j, pm),
                            pose.world_rotations[j], kAngleStep);
      c.pivot = s.body.joints.row(j).transpose();
    } else {
      c.kind = kBeta;
      c.index = k;
    }
  }
  // E = Σ weight·r²: H = 2 Σ weight·JᵀJ, b = 2 Σ weight·r·J; J built a row per residual.
  const Eigen::Index m = static_cast<Eigen::Index>(s.residuals.size());
  Eigen::MatrixXd jw(m, n);  // rows scaled by √(2·weight)
  Eigen::VectorXd rw(m);     // residuals scaled alike
  Eigen::VectorXd joint_weight(skel.NumJoints());
  for (Eigen::Index k_res = 0; k_res < m; ++k_res) {
    const Residual& res = s.residuals[k_res];
    const Camera& cam = cameras_[res.view];
    const Eigen::Vector3d xw = s.body.vertices.row(res.vertex).transpose();
    const double sw = std::sqrt(2 * res.weight);
    const Eigen::RowVector3d gd =
        sw * (res.g.cast<double>().transpose() * cam.ProjectJacobian(xw));  // ∂r/∂X
    // Turning about ω through pivot p moves r by gd·(ω × (X − p)) = ω·((X − p) × gd).
    const Eigen::Vector3d xg = xw.cross(gd.transpose());
    rw[k_res] = sw * res.r;
    // How much of the vertex follows each joint: the weights of its parts, summed up each part's
    // chain to the root.
    const auto& parts = topology_.vertex_parts[res.vertex];
    const auto& weights = topology_.vertex_weights[res.vertex];
    joint_weight.setZero();
    for (int q = 0; q < Topology::kParts && parts[q] >= 0; ++q)
      for (int j = parts[q]; j >= 0; j = skel.joint(j).parent) joint_weight[j] += weights[q];
    for (int k = 0; k < n; ++k) {
      const Column& c = cols[k];
      double value = 0;
      switch (c.kind) {
        case kTransl:
          value = gd[c.index];
          break;
        case kOrient:
          value = c.omega.dot(xg - c.pivot.cross(gd.transpose()));
          break;
        case kDof: {
          const double w = joint_weight[c.index];
          value = w == 0 ? 0.0 : w * c.omega.dot(xg - c.pivot.cross(gd.transpose()));
          break;
        }
        case kBeta:
          value = shape[c.index].rows() > 0 ? gd.dot(shape[c.index].row(res.vertex)) : 0.0;
          break;
      }
      jw(k_res, k) = value;
    }
  }
  h->setZero(n, n);
  h->selfadjointView<Eigen::Lower>().rankUpdate(jw.transpose());
  *h = h->selfadjointView<Eigen::Lower>();
  *b = jw.transpose() * rw;
  for (int k = 0; k < n; ++k) {
    const int i = free[k];
    (*h)(k, k) += prior_weight_ * prior_.hessian[i];
    (*b)[k] += prior_weight_ * prior_.hessian[i] * (s.x[i] - prior_.centre[i]);
  }
}

absl::Status ContourEnergy::ShapeColumns(const State& s, const std::vector<int>& free,
                                         std::vector<Vertices>* shape) {
  shape->assign(free.size(), Vertices());
  std::vector<int> betas;  // positions in `free` of the shape coefficients
  for (size_t k = 0; k < free.size(); ++k)
    if (free[k] >= 6 + layout_.num_dofs) betas.push_back(static_cast<int>(k));
  if (betas.empty()) return absl::OkStatus();
  std::vector<absl::Status> status(betas.size());
  const int workers = std::min<int>(team_->size(), betas.size());
  team_->Run(workers, [&](int w) {
    BodyMesh m;
    for (size_t k = w; k < betas.size(); k += workers) {
      Eigen::VectorXd xp = s.x;
      xp[free[betas[k]]] += options_.shape_step;
      status[k] = evaluator_.synthesizer().Synthesize(layout_.FromVector(xp), &m);
      if (status[k].ok())
        (*shape)[betas[k]] = (m.vertices - s.body.vertices) / options_.shape_step;
    }
  });
  syntheses_ += static_cast<int64_t>(betas.size());
  for (const absl::Status& st : status) SCAPE_RETURN_IF_ERROR(st);
  return absl::OkStatus();
}

}  // namespace

absl::Status ContourFitOptions::Validate() const {
  if (iterations < 0) return absl::InvalidArgumentError("ContourFitOptions.iterations must be >= 0");
  if (!(huber_px > 0)) return absl::InvalidArgumentError("ContourFitOptions.huber_px must be > 0");
  if (!(max_distance_px > huber_px))
    return absl::InvalidArgumentError("ContourFitOptions.max_distance_px must be > huber_px");
  if (!(a > 0 && a < 1)) return absl::InvalidArgumentError("ContourFitOptions.a must be in (0, 1)");
  if (!(min_relative_decrease >= 0))
    return absl::InvalidArgumentError("ContourFitOptions.min_relative_decrease must be >= 0");
  if (round_iterations < 1)
    return absl::InvalidArgumentError("ContourFitOptions.round_iterations must be >= 1");
  if (!(shape_step > 0))
    return absl::InvalidArgumentError("ContourFitOptions.shape_step must be > 0");
  return absl::OkStatus();
}

absl::StatusOr<ContourFitResult> FitContours(const HypothesisEvaluator& evaluator,
                                             const ParameterLayout& layout, Eigen::VectorXd x,
                                             const std::vector<int>& free,
                                             const Eigen::VectorXd& lower,
                                             const Eigen::VectorXd& upper,
                                             const DiagonalPrior& prior, double prior_weight,
                                             const ContourFitOptions& options,
                                             const std::function<bool()>& out_of_time,
                                             ForkJoinTeam* team) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  const int d = layout.Size();
  if (x.size() != d || lower.size() != d || upper.size() != d || prior.hessian.size() != d ||
      prior.centre.size() != d)
    return absl::InvalidArgumentError(
        absl::StrCat("contour fit: vectors must have the layout's ", d, " entries"));
  for (const int i : free)
    if (i < 0 || i >= d)
      return absl::InvalidArgumentError(absl::StrCat("contour fit: free dimension ", i));
  if (team == nullptr) return absl::InvalidArgumentError("contour fit: no team");
  if (evaluator.Outlines().empty())
    return absl::FailedPreconditionError("contour fit: no observations");
  ContourEnergy energy(evaluator, layout, prior, prior_weight, options, team);
  // Outer rounds on synthesized and rendered bodies; within a round, Levenberg–Marquardt steps on
  // the body moved as the Jacobian models it, with the round's outline vertices (no synthesis, no
  // rendering), then the round's answer synthesized and rendered, and kept when it lowers the
  // energy.
  State current, inner, trial;
  SCAPE_RETURN_IF_ERROR(energy.Evaluate(x.cwiseMax(lower).cwiseMin(upper), &current));
  ContourFitResult result;
  result.start_energy = current.energy;
  const int n = static_cast<int>(free.size());
  double lambda = 1e-3;
  Eigen::MatrixXd h;
  Eigen::VectorXd b;
  std::vector<Vertices> shape;
  while (result.iterations < options.iterations && n > 0) {
    const int round_end = result.iterations + options.round_iterations;
    SCAPE_RETURN_IF_ERROR(energy.ShapeColumns(current, free, &shape));
    inner = current;
    energy.Normal(inner, free, shape, &h, &b);
    int accepted = 0;
    while (result.iterations < options.iterations && result.iterations < round_end) {
      if (out_of_time()) {
        result.stopped = true;
        break;
      }
      Eigen::MatrixXd a = h;
      for (int k = 0; k < n; ++k) a(k, k) += lambda * h(k, k) + 1e-12;
      const Eigen::VectorXd step = a.ldlt().solve(-b);
      Eigen::VectorXd xt = inner.x;
      for (int k = 0; k < n; ++k) xt[free[k]] += step[k];
      xt = xt.cwiseMax(lower).cwiseMin(upper);
      SCAPE_RETURN_IF_ERROR(energy.EvaluateSkinned(current, free, shape, xt, &trial));
      ++result.iterations;
      if (trial.energy < inner.energy) {
        const double decrease = inner.energy - trial.energy;
        std::swap(inner, trial);
        ++accepted;
        lambda = std::max(lambda / 3, 1e-7);
        if (decrease < options.min_relative_decrease * inner.energy) break;
        energy.Normal(inner, free, shape, &h, &b);
      } else {
        lambda *= 4;
        if (lambda > 1e4) break;
      }
    }
    if (accepted == 0 || inner.energy > options.give_up_above) break;
    SCAPE_RETURN_IF_ERROR(energy.Evaluate(inner.x, &trial));
    if (!(trial.energy < current.energy)) break;
    const double decrease = current.energy - trial.energy;
    std::swap(current, trial);
    result.accepted += accepted;
    if (result.stopped || decrease < options.min_relative_decrease * current.energy ||
        current.energy > options.give_up_above)
      break;
  }
  result.x = std::move(current.x);
  result.energy = current.energy;
  result.syntheses = energy.syntheses();
  return result;
}

}  // namespace scape
