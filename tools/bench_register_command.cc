// `scape bench register [--quick] --out DIR [--makehuman-data DIR] [--seed S] [--markers L]
// [--portion F]`: correspondence between databases of different topology (seed:
// kinematic-consensus-correspondence §3.1–§3.2) against known truth. The source database is
// MakeHuman's topology: the template subject at rest, in half of the targets' postures and in new
// sampled ones. The target database is other MakeHuman subjects in sampled postures in another
// topology: the template remeshed once to about 6,500 vertices, each new vertex bound to its point
// on the template's surface, so that every target scan is in that topology (inner
// correspondence, as the seed's MPI database). Where a source vertex belongs on a target is known
// (that subject's own vertex in that posture, projected onto the target). Markers are the
// template's farthest-point sample with, on each target, their true positions (the seed places
// them by hand). RegisterWithConsensus gives both the pairwise correspondences (each target from
// its κ(t)) and the consensus one; "large posture" is the half of the targets farthest from their
// κ(t). Speed: the template registered to one subject remeshed to about 50,000 vertices.
// Correspondence error of a source vertex: the distance between its correspondent on the target
// and its true position. Pictures (DIR/best_pair.png, DIR/worst_pair.png, by pairwise error):
// source, target, pairwise and consensus correspondents coloured by error (blue 0, red >= 20 mm).
// Incomplete scans (§3.3) and shape controls (§4): BenchHoles and BenchControls below. Prints a
// summary and writes DIR/bench_register.json.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/body/human_skeleton.h"
#include "core/databases/makehuman.h"
#include "core/geometry/mesh_ops.h"
#include "core/geometry/mesh_preview.h"
#include "core/geometry/remesh.h"
#include "core/learn/scape_learner.h"
#include "core/measure/measurements.h"
#include "core/measure/shape_controls.h"
#include "core/register/consensus_registration.h"
#include "core/register/hole_filling.h"
#include "core/register/nonrigid_registration.h"
#include "core/register/scan_registration.h"
#include "core/register/surface_index.h"
#include "core/util/log.h"
#include "core/util/progress.h"
#include "core/util/status_macros.h"
#include "tools/command.h"
#include "tools/database_source.h"

namespace scape::tools {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

struct BenchRegisterArgs {
  std::string makehuman_data = "../shared/makehuman";
  std::string out = "out/bench/register";
  bool quick = false;
  uint64_t seed = 1;
  int threads = 2;
  int markers = 64;
  // Iterations of the marker stage and of each data stage of the seed's schedule.
  int marker_iterations = 6, data_iterations = 6;
  double portion = 1.0;  // best fraction of pairs in the joint fit
};

struct Plan {
  int subjects, postures_per_subject, source_postures, markers, target_vertices, speed_vertices;
};

// A remeshing of `mesh` to about `vertices` vertices: equilateral faces with F ≈ 2V give the edge
// length, then one correction of it by the square root of the count's ratio.
absl::StatusOr<TriMesh> RemeshTo(const TriMesh& mesh, int vertices) {
  RemeshOptions o;
  o.target_edge_length = std::sqrt(4 * SurfaceArea(mesh) / (std::sqrt(3.0) * 2 * vertices));
  o.iterations = 8;
  SCAPE_ASSIGN_OR_RETURN(TriMesh first, IsotropicRemesh(mesh, o));
  o.target_edge_length *= std::sqrt(static_cast<double>(first.NumVertices()) / vertices);
  return IsotropicRemesh(mesh, o);
}

double Mean(const Eigen::VectorXd& e) { return e.size() ? e.mean() : 0; }
double Percentile(Eigen::VectorXd e, double q) {
  if (e.size() == 0) return 0;
  std::sort(e.data(), e.data() + e.size());
  return e[std::min<Eigen::Index>(e.size() - 1, static_cast<Eigen::Index>(q * (e.size() - 1)))];
}

// Per face, the mean of its corners' errors over 20 mm, for the picture.
std::vector<double> FaceHeat(const Faces& faces, const Eigen::VectorXd& error) {
  std::vector<double> h(faces.rows());
  for (int f = 0; f < faces.rows(); ++f)
    h[f] = (error[faces(f, 0)] + error[faces(f, 1)] + error[faces(f, 2)]) / 3 / 0.02;
  return h;
}

// The model §3.3 and §4 are measured on: learned from MakeHuman subjects (the database generated
// here: a few poses, `subjects` shapes), with its shape controls.
absl::StatusOr<std::shared_ptr<const ScapeModel>> LearnBenchModel(const BenchRegisterArgs& a,
                                                                  int subjects) {
  const auto t0 = Clock::now();
  DatabaseSource source;
  source.source = "makehuman";
  source.makehuman = a.makehuman_data;
  source.poses = 8;
  source.subjects = subjects;
  source.seed = a.seed;
  SCAPE_ASSIGN_OR_RETURN(const Database db, source.Load());
  LearnOptions lo;
  lo.holdout_every = 0;
  ProgressDisplay progress("learn", "", 0);
  SCAPE_ASSIGN_OR_RETURN(ScapeModel learned,
                         LearnScapeModel(db, lo, nullptr, [&](const std::string& step, double f) {
                           progress.UpdateFraction("learn: " + step, f);
                         }));
  auto model = std::make_shared<ScapeModel>(std::move(learned));
  SCAPE_ASSIGN_OR_RETURN(model->controls, LearnShapeControls(*model));
  spdlog::info(
      "bench register: a {}-component model of {} MakeHuman subjects and its controls "
      "({:.1f} s)",
      model->NumBetas(), subjects, Seconds(t0));
  return std::shared_ptr<const ScapeModel>(model);
}

// Intuitive shape controls (seed §4, Fig. 16) on the bench's model. Requests: every control of
// bodies sampled from the model's shape space (another seed than the controls' own), all eight
// given; requested against measured, as the largest error over the requests of the lengths
// (height, arm and leg length, shoulder width), the girths (chest, waist, hip) and the weight.
// Leak: the mean body and the same with the leg length 3 cm longer, through each map alone (no
// correction): the largest PartShapeChange over the head, the chest and each arm's parts. Picture
// (DIR/controls.png): the mean body, +3 cm of leg by the part-restricted map and by the
// unrestricted one, coloured by each part's shape change (blue 0, red >= 5 mm).
absl::StatusOr<json> BenchControls(const BenchRegisterArgs& a, const Synthesizer& synthesizer,
                                   int requests) {
  const auto t0 = Clock::now();
  const ScapeModel& model = synthesizer.model();
  const ShapeControlMaps& c = model.controls;
  const int nc = static_cast<int>(c.names.size());
  const auto is = [&](int i, const char* name) { return c.names[i] == name; };
  std::mt19937_64 rng(a.seed + 101);
  std::normal_distribution<double> normal;
  json per_kind = json::object();
  double length_err[2] = {0, 0}, girth_err[2] = {0, 0}, weight_err[2] = {0, 0};
  double iterations[2] = {0, 0};
  ProgressDisplay progress("controls", "requests", requests);
  for (int r = 0; r < requests; ++r) {
    progress.Update(r);
    Eigen::VectorXd betas(model.NumBetas());
    for (int b = 0; b < betas.size(); ++b) betas[b] = std::clamp(normal(rng), -2.0, 2.0);
    SCAPE_ASSIGN_OR_RETURN(const BodyMeasurements truth, MeasureBody(synthesizer, betas));
    const Eigen::VectorXd want = ControlValues(truth);
    for (int kind = 0; kind < 2; ++kind) {
      ControlRequest request;
      request.kind = kind == 0 ? ControlMapKind::kPartRestricted : ControlMapKind::kUnrestricted;
      for (int i = 0; i < nc; ++i) request.values[c.names[i]] = want[i];
      SCAPE_ASSIGN_OR_RETURN(const ControlledBody body, ShapeFromControls(synthesizer, request));
      iterations[kind] += static_cast<double>(body.iterations) / requests;
      for (int i = 0; i < nc; ++i) {
        const double e = std::abs(body.measured[i] - want[i]);
        double& slot = is(i, "weight")                                 ? weight_err[kind]
                       : c.names[i].find("girth") != std::string::npos ? girth_err[kind]
                                                                       : length_err[kind];
        slot = std::max(slot, e);
      }
    }
  }
  // The leak of a 3 cm leg-length change.
  const int leg =
      static_cast<int>(std::find(c.names.begin(), c.names.end(), "leg_length") - c.names.begin());
  Eigen::VectorXd z0 = Eigen::VectorXd::Zero(nc), z1 = z0;
  z1[leg] = 0.03 / c.stddev[leg];
  const Skeleton& skel = model.skeleton;
  std::vector<int> untouched;
  for (const char* p : {"head", "chest", "l_upper_arm", "r_upper_arm", "l_forearm", "r_forearm",
                        "l_hand", "r_hand"})
    untouched.push_back(skel.FindJoint(p));
  double leak[2] = {0, 0}, legs[2] = {0, 0};
  std::vector<TriMesh> shown;
  std::vector<std::vector<double>> heat;
  BodyMesh base;
  for (int kind = 0; kind < 2; ++kind) {
    const ControlMapKind k =
        kind == 0 ? ControlMapKind::kPartRestricted : ControlMapKind::kUnrestricted;
    BodyParams pa = MapControls(c, z0, k), pb = MapControls(c, z1, k);
    pa.body_pose = pb.body_pose = Eigen::VectorXd::Zero(skel.NumPoseDofs());
    BodyMesh mb;
    SCAPE_RETURN_IF_ERROR(synthesizer.Synthesize(pa, &base));
    SCAPE_RETURN_IF_ERROR(synthesizer.Synthesize(pb, &mb));
    const TriMesh ta{base.vertices, model.template_mesh.faces};
    std::vector<double> part_change(skel.NumJoints());
    for (int j = 0; j < skel.NumJoints(); ++j)
      part_change[j] = PartShapeChange(ta, mb.vertices, model.face_part, j);
    for (int j : untouched) leak[kind] = std::max(leak[kind], part_change[j]);
    legs[kind] =
        std::max(part_change[skel.FindJoint("l_thigh")], part_change[skel.FindJoint("l_shin")]);
    if (kind == 0) {
      shown.push_back(ta);
      heat.push_back(std::vector<double>(model.NumFaces(), 0.0));
    }
    shown.push_back(TriMesh{mb.vertices, model.template_mesh.faces});
    std::vector<double> h(model.NumFaces());
    for (int f = 0; f < model.NumFaces(); ++f) h[f] = part_change[model.face_part[f]] / 0.005;
    heat.push_back(std::move(h));
  }
  PreviewOptions po;
  po.face_heat = heat;
  SCAPE_RETURN_IF_ERROR(WriteMeshPreview(a.out + "/controls.png", shown, {}, po));
  return json{{"control_model_components", model.NumBetas()},
              {"control_requests", requests},
              {"control_length_error_mm", 1000 * length_err[0]},
              {"control_girth_error_mm", 1000 * girth_err[0]},
              {"control_weight_error_kg", weight_err[0]},
              {"control_iterations", iterations[0]},
              {"unrestricted_control_length_error_mm", 1000 * length_err[1]},
              {"unrestricted_control_girth_error_mm", 1000 * girth_err[1]},
              {"unrestricted_control_weight_error_kg", weight_err[1]},
              {"unrestricted_control_iterations", iterations[1]},
              {"control_leak_mm", 1000 * leak[0]},
              {"unrestricted_control_leak_mm", 1000 * leak[1]},
              {"control_leg_change_mm", 1000 * legs[0]},
              {"unrestricted_control_leg_change_mm", 1000 * legs[1]},
              {"control_seconds", Seconds(t0)}};
}

// Incomplete scans (§3.3): held-out MakeHuman subjects at rest carried into the targets' topology
// (the scans), cut where scanners miss: both armpits (6 cm around a point 7 cm below each shoulder
// joint), the crotch (7 cm around a point 9 cm below the hip joints' midpoint), the soles (the
// lowest 12 mm), the top of the head (the highest 35 mm) and three random patches (4.5 cm around
// random body points between 0.5 and 1.4 m high). The bench's model's template is registered onto
// each (markers whose true point lies in a hole dropped) and its holes filled (FillHoles); the
// error of the template vertices whose true point lies in a hole, filled by the model's patches
// and by the registration's deformed template alone: their distance to the true surface (and,
// *_correspondence_error_mm, to their true points). Picture (DIR/holes.png, the first subject): the
// scan, the template fill and the model's fill coloured by the distance (blue 0, red >= 10 mm).
absl::StatusOr<json> BenchHoles(const BenchRegisterArgs& a, const MakeHumanGenerator& gen,
                                const SurfacePoints& binding, const Faces& scan_faces,
                                const std::vector<int>& marker_vertices,
                                const Synthesizer& synthesizer, int subjects) {
  const auto t0 = Clock::now();
  const ScapeModel& model = synthesizer.model();
  const Faces& faces = model.template_mesh.faces;
  std::mt19937_64 rng(a.seed + 202);
  NonrigidOptions options;
  options.threads = a.threads;
  std::vector<double> e_model, e_template, c_model, c_template;
  double removed = 0;
  ProgressDisplay progress("holes", "subjects", subjects);
  for (int i = 0; i < subjects; ++i) {
    progress.Update(i);
    SCAPE_ASSIGN_OR_RETURN(const MakeHumanBody body, gen.MakeBody(gen.SampleSubject(rng)));
    const Vertices& truth = body.vertices;
    const double lo = truth.col(2).minCoeff(), hi = truth.col(2).maxCoeff();
    std::vector<std::pair<Eigen::Vector3d, double>> balls;
    for (int part : {kLeftUpperArm, kRightUpperArm})
      balls.emplace_back(body.joints.row(part).transpose() + Eigen::Vector3d(0, 0, -0.07), 0.06);
    balls.emplace_back(
        0.5 * (body.joints.row(kLeftThigh) + body.joints.row(kRightThigh)).transpose() +
            Eigen::Vector3d(0, 0, -0.09),
        0.07);
    for (int patch = 0; patch < 3;) {
      const int v = std::uniform_int_distribution<int>(0, truth.rows() - 1)(rng);
      if (truth(v, 2) < 0.5 || truth(v, 2) > 1.4) continue;
      balls.emplace_back(truth.row(v).transpose(), 0.045);
      ++patch;
    }
    const auto in_hole = [&](const Eigen::Vector3d& p) {
      if (p.z() < lo + 0.012 || p.z() > hi - 0.035) return true;
      for (const auto& [c, r] : balls)
        if ((p - c).norm() < r) return true;
      return false;
    };
    const Vertices scan = binding.On(truth, faces);
    std::vector<int> kept;
    for (int f = 0; f < scan_faces.rows(); ++f) {
      const Eigen::Vector3d c =
          (scan.row(scan_faces(f, 0)) + scan.row(scan_faces(f, 1)) + scan.row(scan_faces(f, 2)))
              .transpose() /
          3;
      if (!in_hole(c)) kept.push_back(f);
    }
    removed += (1.0 - static_cast<double>(kept.size()) / scan_faces.rows()) / subjects;
    Faces holey(kept.size(), 3);
    for (size_t f = 0; f < kept.size(); ++f) holey.row(f) = scan_faces.row(kept[f]);
    SCAPE_ASSIGN_OR_RETURN(const SurfaceIndex index,
                           SurfaceIndex::Build(TargetSurface{scan, {}, holey}, "holey scan"));
    std::vector<RegistrationMarker> markers;
    for (int v : marker_vertices)
      if (!in_hole(truth.row(v).transpose())) markers.push_back({v, truth.row(v).transpose()});
    SCAPE_ASSIGN_OR_RETURN(const NonrigidResult reg,
                           RegisterNonrigid(model.template_mesh, index, markers, options));
    SCAPE_ASSIGN_OR_RETURN(const HoleFillResult fill, FillHoles(synthesizer, reg));
    // A filled vertex's error: its distance to the true surface (the fill's shape; how far it slid
    // along the surface is the correspondence's error, measured above).
    SCAPE_ASSIGN_OR_RETURN(const SurfaceIndex truth_index,
                           SurfaceIndex::Build(TargetSurface{truth, {}, faces}, "truth"));
    const auto off_surface = [&](const Eigen::Vector3d& p) {
      SurfaceMatch m;
      truth_index.Closest(p, Eigen::Vector3d::UnitZ(), -2, &m, 16);
      return m.distance;
    };
    Eigen::VectorXd err_model = Eigen::VectorXd::Zero(truth.rows()), err_template = err_model;
    for (int v = 0; v < truth.rows(); ++v) {
      if (!in_hole(truth.row(v).transpose())) continue;
      err_model[v] = off_surface(fill.filled.row(v).transpose());
      err_template[v] = off_surface(reg.vertices.row(v).transpose());
      e_model.push_back(err_model[v]);
      e_template.push_back(err_template[v]);
      c_model.push_back((fill.filled.row(v) - truth.row(v)).norm());
      c_template.push_back((reg.vertices.row(v) - truth.row(v)).norm());
    }
    if (i == 0) {
      PreviewOptions po;
      po.face_heat = {{}, FaceHeat(faces, 2 * err_template), FaceHeat(faces, 2 * err_model)};
      SCAPE_RETURN_IF_ERROR(WriteMeshPreview(
          a.out + "/holes.png",
          {TriMesh{scan, holey}, TriMesh{reg.vertices, faces}, TriMesh{fill.filled, faces}}, {},
          po));
    }
  }
  const Eigen::VectorXd em = Eigen::Map<const Eigen::VectorXd>(e_model.data(), e_model.size());
  const Eigen::VectorXd et =
      Eigen::Map<const Eigen::VectorXd>(e_template.data(), e_template.size());
  return json{
      {"hole_subjects", subjects},
      {"hole_scan_faces_removed", removed},
      {"hole_vertices", e_model.size()},
      {"hole_fill_error_mm", 1000 * Mean(em)},
      {"hole_fill_error_p95_mm", 1000 * Percentile(em, 0.95)},
      {"template_fill_error_mm", 1000 * Mean(et)},
      {"template_fill_error_p95_mm", 1000 * Percentile(et, 0.95)},
      {"hole_fill_correspondence_error_mm",
       1000 * std::accumulate(c_model.begin(), c_model.end(), 0.0) / c_model.size()},
      {"template_fill_correspondence_error_mm",
       1000 * std::accumulate(c_template.begin(), c_template.end(), 0.0) / c_template.size()},
      {"hole_seconds", Seconds(t0)}};
}

int RunBenchRegister(const BenchRegisterArgs& a) {
  const auto t_start = Clock::now();
  if (a.markers < 1) return Fail(absl::InvalidArgumentError("--markers must be >= 1"));
  const Plan plan =
      a.quick ? Plan{3, 3, 8, a.markers, 6500, 50000} : Plan{6, 4, 16, a.markers, 6500, 50000};
  auto gen = MakeHumanGenerator::Load(a.makehuman_data);
  if (!gen.ok()) return Fail(gen.status());
  std::filesystem::create_directories(a.out);
  const Faces& faces = gen->Template().template_mesh.faces;
  const MakeHumanBody& templ = gen->TemplateBody();
  const int nv = static_cast<int>(templ.vertices.rows());
  const std::vector<int> marker_vertices = SpreadVertices(templ.vertices, plan.markers);
  const auto markers_of = [&](const Vertices& v) {
    Vertices m(marker_vertices.size(), 3);
    for (size_t l = 0; l < marker_vertices.size(); ++l) m.row(l) = v.row(marker_vertices[l]);
    return m;
  };

  // Target topology: the template body remeshed once, each new vertex bound to the point of the
  // template's surface it lies on (face, barycentric), so that every subject in every posture is
  // a target scan in that topology (a database in inner correspondence, as the seed's MPI).
  auto remeshed = RemeshTo(TriMesh{templ.vertices, faces}, plan.target_vertices);
  if (!remeshed.ok()) return Fail(remeshed.status());
  auto templ_index = SurfaceIndex::Build(TargetSurface{templ.vertices, {}, faces}, "template");
  if (!templ_index.ok()) return Fail(templ_index.status());
  SurfacePoints binding;
  binding.face.resize(remeshed->NumVertices());
  binding.barycentric.resize(remeshed->NumVertices(), 3);
  for (int j = 0; j < remeshed->NumVertices(); ++j) {
    SurfaceMatch m;
    templ_index->Closest(remeshed->vertices.row(j).transpose(), Eigen::Vector3d::UnitZ(), -2, &m,
                         16);
    binding.face[j] = std::max(m.face, 0);
    binding.barycentric.row(j) = m.barycentric.transpose();
  }

  // Targets: other subjects in sampled postures. Sources: the template subject at rest, in the
  // first half of the target postures (those targets have a source in their posture), and in new
  // sampled postures.
  std::mt19937_64 rng(a.seed);
  ScanSet sources{faces, {templ.vertices}}, target_set{remeshed->faces, {}};
  std::vector<Vertices> truths, target_markers;
  std::vector<std::string> names;
  const auto t_targets = Clock::now();
  std::vector<MakeHumanPose> target_poses;
  std::vector<Vertices> posed_truths;  // the targets' bodies in MakeHuman's topology
  std::vector<SurfaceIndex> target_index;  // per target
  ProgressDisplay progress("bench register: targets", "targets",
                           plan.subjects * plan.postures_per_subject);
  for (int s = 0; s < plan.subjects; ++s) {
    progress.Update(s * plan.postures_per_subject);
    auto body = gen->MakeBody(gen->SampleSubject(rng));
    if (!body.ok()) return Fail(body.status());
    for (int p = 0; p < plan.postures_per_subject; ++p) {
      target_poses.push_back(gen->SamplePose(rng));
      auto posed = gen->PoseBody(*body, target_poses.back());
      if (!posed.ok()) return Fail(posed.status());
      posed_truths.push_back(*posed);
      Vertices scan = binding.On(*posed, faces);
      auto index = SurfaceIndex::Build(TargetSurface{scan, {}, remeshed->faces}, "target");
      if (!index.ok()) return Fail(index.status());
      Vertices truth(nv, 3);
      const Vertices normals = VertexNormals(TriMesh{*posed, faces});
      for (int i = 0; i < nv; ++i) {
        SurfaceMatch m;
        index->Closest(posed->row(i).transpose(), normals.row(i).transpose(), 0.0, &m, 16);
        truth.row(i) = m.point.transpose();
      }
      target_index.push_back(std::move(*index));
      truths.push_back(std::move(truth));
      target_markers.push_back(markers_of(*posed));
      target_set.scans.push_back(std::move(scan));
      names.push_back(absl::StrCat("subject", s, "_posture", p));
    }
  }
  for (size_t t = 0; t < target_poses.size() / 2; ++t) {
    auto v = gen->PoseBody(templ, target_poses[t]);
    if (!v.ok()) return Fail(v.status());
    sources.scans.push_back(*v);
  }
  while (static_cast<int>(sources.scans.size()) < plan.source_postures) {
    auto v = gen->PoseBody(templ, gen->SamplePose(rng));
    if (!v.ok()) return Fail(v.status());
    sources.scans.push_back(*v);
  }
  CoreLog().info("bench register: {} targets of {} vertices, {} source scans, in {:.1f} s",
                 target_set.scans.size(), remeshed->NumVertices(), sources.scans.size(),
                 Seconds(t_targets));

  ConsensusOptions co;
  co.registration.threads = a.threads;
  co.registration.stages = SeedSchedule();
  for (size_t k = 0; k < co.registration.stages.size(); ++k)
    co.registration.stages[k].iterations = k == 0 ? a.marker_iterations : a.data_iterations;
  co.portion = a.portion;
  co.progress = [&](const std::string& step, double f) {
    progress.UpdateFraction("bench register: " + step, f);
  };
  auto cr = RegisterWithConsensus(sources, target_set, marker_vertices, target_markers, co);
  if (!cr.ok()) return Fail(cr.status());
  const int nt = static_cast<int>(target_set.scans.size());

  // Errors per target: the pairwise and the consensus correspondents against the truth.
  std::vector<Eigen::VectorXd> e_pairwise(nt), e_consensus(nt);
  for (int t = 0; t < nt; ++t) {
    e_pairwise[t] =
        (cr->pairwise[t].On(target_set.scans[t], target_set.faces) - truths[t]).rowwise().norm();
    e_consensus[t] =
        (cr->consensus.On(target_set.scans[t], target_set.faces) - truths[t]).rowwise().norm();
  }
  // Large posture differences: the targets farther than the median from their κ(t).
  std::vector<double> kd = cr->kappa_distance_m;
  std::nth_element(kd.begin(), kd.begin() + nt / 2, kd.end());
  const double median_kappa = kd[nt / 2];
  const auto pooled = [&](const std::vector<Eigen::VectorXd>& e, bool large_only) {
    std::vector<double> all;
    for (int t = 0; t < nt; ++t) {
      if (large_only && cr->kappa_distance_m[t] < median_kappa) continue;
      all.insert(all.end(), e[t].data(), e[t].data() + e[t].size());
    }
    return Eigen::VectorXd(Eigen::Map<Eigen::VectorXd>(all.data(), all.size()));
  };
  const Eigen::VectorXd e_pair = pooled(e_pairwise, false), e_cons = pooled(e_consensus, false);
  const Eigen::VectorXd e_pair_large = pooled(e_pairwise, true),
                        e_cons_large = pooled(e_consensus, true);
  json pairs = json::array();
  for (int t = 0; t < nt; ++t) {
    pairs.push_back(
        {{"target", names[t]},
         {"source_posture", cr->kappa[t]},
         {"posture_distance_m", cr->kappa_distance_m[t]},
         {"large_posture", cr->kappa_distance_m[t] >= median_kappa},
         {"in_joint_fit", std::find(cr->used.begin(), cr->used.end(), t) != cr->used.end()},
         {"pairwise_correspondence_error_mm", 1000 * Mean(e_pairwise[t])},
         {"correspondence_error_mm", 1000 * Mean(e_consensus[t])}});
    CoreLog().info(
        "bench register: {} (source {}, {:.3f} m away): pairwise {:.2f} mm, consensus "
        "{:.2f} mm",
        names[t], cr->kappa[t], cr->kappa_distance_m[t], 1000 * Mean(e_pairwise[t]),
        1000 * Mean(e_consensus[t]));
  }

  // The floor: each of the first targets registered from its own body (the subject itself in
  // that posture, MakeHuman's topology) with the same markers: what the schedule and the target's
  // resolution leave when the source is perfect.
  constexpr int kFloorTargets = 3;
  std::vector<Eigen::VectorXd> e_floor;
  progress.Begin("bench register: floor", "targets", std::min(nt, kFloorTargets));
  for (int t = 0; t < std::min(nt, kFloorTargets); ++t) {
    progress.Update(t);
    const SurfaceIndex& index = target_index[t];
    std::vector<RegistrationMarker> m;
    for (size_t l = 0; l < marker_vertices.size(); ++l)
      m.push_back({marker_vertices[l], target_markers[t].row(l).transpose()});
    auto r = RegisterNonrigid(TriMesh{posed_truths[t], faces}, index, m, co.registration);
    if (!r.ok()) return Fail(r.status());
    Eigen::VectorXd e(nv);
    for (int i = 0; i < nv; ++i) {
      SurfaceMatch sm;
      index.Closest(r->vertices.row(i).transpose(), Eigen::Vector3d::UnitZ(), -2, &sm, 16);
      e[i] = (sm.point - truths[t].row(i).transpose()).norm();
    }
    e_floor.push_back(e);
  }
  const Eigen::VectorXd e_floor_all = [&] {
    std::vector<double> all;
    for (const Eigen::VectorXd& e : e_floor) all.insert(all.end(), e.data(), e.data() + e.size());
    return Eigen::VectorXd(Eigen::Map<Eigen::VectorXd>(all.data(), all.size()));
  }();

  // Mean error per body part (each vertex in the part of its first face).
  std::vector<int> vertex_part(nv, 0);
  {
    const std::vector<int>& face_part = gen->Template().face_part;
    std::vector<uint8_t> seen(nv, 0);
    for (int f = 0; f < faces.rows(); ++f)
      for (int k = 0; k < 3; ++k)
        if (!seen[faces(f, k)]) seen[faces(f, k)] = 1, vertex_part[faces(f, k)] = face_part[f];
  }
  const auto part_errors = [&](const std::vector<Eigen::VectorXd>& e) {
    const std::vector<Joint>& joints = gen->Template().joints;
    std::vector<double> sum(joints.size(), 0);
    std::vector<int> count(joints.size(), 0);
    for (const Eigen::VectorXd& et : e)
      for (int i = 0; i < nv; ++i) sum[vertex_part[i]] += et[i], ++count[vertex_part[i]];
    json j = json::object();
    for (size_t p = 0; p < joints.size(); ++p)
      if (count[p] > 0) j[joints[p].name] = 1000 * sum[p] / count[p];
    return j;
  };

  // Pictures of the targets with the largest and smallest pairwise error: the source scan, the
  // target, the pairwise and the consensus correspondents on the target coloured by their error.
  const auto picture = [&](int t, const std::string& file) -> absl::Status {
    PreviewOptions po;
    po.face_heat = {{}, {}, FaceHeat(faces, e_pairwise[t]), FaceHeat(faces, e_consensus[t])};
    return WriteMeshPreview(
        a.out + "/" + file,
        {TriMesh{sources.scans[cr->kappa[t]], faces},
         TriMesh{target_set.scans[t], target_set.faces},
         TriMesh{cr->pairwise[t].On(target_set.scans[t], target_set.faces), faces},
         TriMesh{cr->consensus.On(target_set.scans[t], target_set.faces), faces}},
        {}, po);
  };
  int best = 0, worst = 0;
  for (int t = 0; t < nt; ++t) {
    if (Mean(e_pairwise[t]) < Mean(e_pairwise[best])) best = t;
    if (Mean(e_pairwise[t]) > Mean(e_pairwise[worst])) worst = t;
  }
  if (absl::Status s = picture(best, "best_pair.png"); !s.ok()) return Fail(s);
  if (absl::Status s = picture(worst, "worst_pair.png"); !s.ok()) return Fail(s);

  NonrigidOptions options = co.registration;
  progress.Begin("bench register: speed", "", 0);
  // Speed: the template onto one subject remeshed to about 50,000 vertices.
  std::mt19937_64 speed_rng(a.seed + 7);
  auto body = gen->MakeBody(gen->SampleSubject(speed_rng));
  if (!body.ok()) return Fail(body.status());
  auto dense = RemeshTo(TriMesh{body->vertices, faces}, plan.speed_vertices);
  if (!dense.ok()) return Fail(dense.status());
  auto dense_index = SurfaceIndex::Build(TargetSurface{dense->vertices, {}, dense->faces}, "dense");
  if (!dense_index.ok()) return Fail(dense_index.status());
  std::vector<RegistrationMarker> speed_markers;
  for (int v : marker_vertices) speed_markers.push_back({v, body->vertices.row(v).transpose()});
  auto speed =
      RegisterNonrigid(TriMesh{templ.vertices, faces}, *dense_index, speed_markers, options);
  if (!speed.ok()) return Fail(speed.status());

  progress.Begin("bench register", "", 0);
  const int model_subjects = a.quick ? 24 : 60;
  auto bench_model = LearnBenchModel(a, model_subjects);
  if (!bench_model.ok()) return Fail(bench_model.status());
  auto bench_synth = Synthesizer::Create(*bench_model);
  if (!bench_synth.ok()) return Fail(bench_synth.status());
  auto controls = BenchControls(a, **bench_synth, a.quick ? 8 : 24);
  if (!controls.ok()) return Fail(controls.status());
  auto holes = BenchHoles(a, *gen, binding, remeshed->faces, marker_vertices, **bench_synth,
                          a.quick ? 3 : 8);
  if (!holes.ok()) return Fail(holes.status());

  json out = {{"benchmark", "register"},
              {"quick", a.quick},
              {"source_vertices", nv},
              {"source_postures", sources.scans.size()},
              {"targets", nt},
              {"target_vertices", remeshed->NumVertices()},
              {"markers", plan.markers},
              {"portion", a.portion},
              {"pairs_in_joint_fit", cr->used.size()},
              {"correspondence_error_mm", 1000 * Mean(e_cons)},
              {"correspondence_error_p95_mm", 1000 * Percentile(e_cons, 0.95)},
              {"pairwise_correspondence_error_mm", 1000 * Mean(e_pair)},
              {"pairwise_correspondence_error_p95_mm", 1000 * Percentile(e_pair, 0.95)},
              {"large_posture_correspondence_error_mm", 1000 * Mean(e_cons_large)},
              {"large_posture_pairwise_correspondence_error_mm", 1000 * Mean(e_pair_large)},
              {"floor_correspondence_error_mm", 1000 * Mean(e_floor_all)},
              {"floor_correspondence_error_p95_mm", 1000 * Percentile(e_floor_all, 0.95)},
              {"part_floor_correspondence_error_mm", part_errors(e_floor)},
              {"part_correspondence_error_mm", part_errors(e_consensus)},
              {"part_pairwise_correspondence_error_mm", part_errors(e_pairwise)},
              {"pairwise_seconds", cr->pairwise_seconds},
              {"joint_fit_seconds", cr->joint_seconds},
              {"registration_seconds", speed->seconds},
              {"registration_scan_vertices", dense->NumVertices()},
              {"registration_threads", a.threads},
              {"pairs", pairs},
              {"seconds", Seconds(t_start)}};
  out["control_model_subjects"] = model_subjects;
  out.update(*controls);
  out.update(*holes);
  if (absl::Status s = WriteJsonFile(a.out + "/bench_register.json", out); !s.ok()) return Fail(s);
  std::fprintf(stderr,
               "correspondence (%d targets of %d vertices, %d-vertex source, %zu source scans):\n"
               "  consensus %.2f mm mean, %.2f mm p95; pairwise %.2f mm mean, %.2f mm p95\n"
               "  large posture differences: consensus %.2f mm, pairwise %.2f mm\n"
               "  floor (a target's own body registered to it): %.2f mm mean, %.2f mm p95\n"
               "registration of the %d-vertex template to a %d-vertex scan: %.2f s on %d threads\n"
               "shape controls (%d requests): lengths %.2f mm, girths %.2f mm, weight %.3f kg "
               "(unrestricted %.2f, %.2f, %.3f); leg +3 cm leaks %.2f mm into head, chest, arms "
               "(unrestricted %.2f mm)\n"
               "holes (%d subjects): the model's fill %.2f mm, the template's %.2f mm\n"
               "whole benchmark %.1f s\n",
               nt, remeshed->NumVertices(), nv, sources.scans.size(), 1000 * Mean(e_cons),
               1000 * Percentile(e_cons, 0.95), 1000 * Mean(e_pair),
               1000 * Percentile(e_pair, 0.95), 1000 * Mean(e_cons_large),
               1000 * Mean(e_pair_large), 1000 * Mean(e_floor_all),
               1000 * Percentile(e_floor_all, 0.95), nv, dense->NumVertices(), speed->seconds,
               a.threads, (*controls)["control_requests"].get<int>(),
               (*controls)["control_length_error_mm"].get<double>(),
               (*controls)["control_girth_error_mm"].get<double>(),
               (*controls)["control_weight_error_kg"].get<double>(),
               (*controls)["unrestricted_control_length_error_mm"].get<double>(),
               (*controls)["unrestricted_control_girth_error_mm"].get<double>(),
               (*controls)["unrestricted_control_weight_error_kg"].get<double>(),
               (*controls)["control_leak_mm"].get<double>(),
               (*controls)["unrestricted_control_leak_mm"].get<double>(),
               (*holes)["hole_subjects"].get<int>(), (*holes)["hole_fill_error_mm"].get<double>(),
               (*holes)["template_fill_error_mm"].get<double>(), Seconds(t_start));
  std::cout << out.dump(2) << "\n";
  return 0;
}

}  // namespace

Command AddBenchRegisterCommand(CLI::App& bench) {
  auto a = std::make_shared<BenchRegisterArgs>();
  CLI::App* cmd = bench.add_subcommand(
      "register",
      "correspondence between databases of different topology on generated MakeHuman bodies: "
      "error against truth, large posture differences, speed (bench_register.json)");
  cmd->add_option("--makehuman-data", a->makehuman_data, "MakeHuman data folder")
      ->capture_default_str();
  cmd->add_option("--out", a->out, "output folder")->capture_default_str();
  cmd->add_flag("--quick", a->quick, "fewer subjects and postures (a few minutes here)");
  cmd->add_option("--seed", a->seed, "random seed")->capture_default_str();
  cmd->add_option("--threads", a->threads, "threads per registration")->capture_default_str();
  cmd->add_option("--markers", a->markers, "markers (farthest-point sample of the template)")
      ->capture_default_str();
  cmd->add_option("--marker-iterations", a->marker_iterations,
                  "iterations of the marker stage (alpha = 0)")
      ->capture_default_str();
  cmd->add_option("--portion", a->portion, "best fraction of pairs in the consensus's joint fit")
      ->capture_default_str();
  cmd->add_option("--data-iterations", a->data_iterations,
                  "iterations of each data stage (alpha 0.5 ... 100)")
      ->capture_default_str();

  Command c;
  c.app = cmd;
  c.run = [a] { return RunBenchRegister(*a); };
  return c;
}

}  // namespace scape::tools
