// `scape bench analyze [--quick] --out DIR [--makehuman-data DIR] [--seed S]`: the
// posture-invariant shape analysis benchmark (seed: posture-invariant-shape-analysis §4) on
// MakeHuman bodies, whose answers are known. Two databases are generated:
//   varying posture (the seed's MPI situation): subjects, each in several sampled postures;
//   standard posture (its CAESAR situation): subjects at rest with small arm variations;
// each analysed as `scape analyze` does (DIR/varying/, DIR/standard/). Then:
//   posture invariance: within- over between-subject spread of the first 10 normalized weights
//     on the varying-posture database, both spaces, and each first component's joint angles;
//   generalization and specificity at k = 10 in millimetres for both spaces: the standard space's
//     own (mean vertex distance); the posture-invariant space's by reconstruction (a left-out
//     mesh's projection rebuilt from the mesh itself, a random shape rebuilt from its nearest
//     sample's mesh; each against that mesh, rigidly aligned), on a subset of meshes;
//   repose (§4.1): subject X in a sampled posture rebuilt in the posture of subject T at rest,
//     against X at rest, aligned, over the body; and the time of one reconstruction;
//   dressed subject (§4.4): a subject at rest under a loose layer (the waist and the arms pushed
//     out along the normals), projected onto the varying-posture database's posture-invariant
//     space (15 components) and rebuilt from the dressed body; height, arm length, leg length and
//     waist girth against the undressed truth (the seed's Table 1: the first three in
//     dressed_measurement_error_mm, the waist, under the loose layer, apart), beside measuring the
//     dressed body itself.
// Prints a summary and writes DIR/bench_analyze.json.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/analysis/shape_analysis.h"
#include "core/body/human_skeleton.h"
#include "core/databases/makehuman.h"
#include "core/geometry/mesh_ops.h"
#include "core/geometry/mesh_preview.h"
#include "core/measure/measurements.h"
#include "core/util/log.h"
#include "core/util/parallel_for.h"
#include "core/util/progress.h"
#include "tools/analysis_report.h"
#include "tools/command.h"

namespace scape::tools {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

struct BenchAnalyzeArgs {
  std::string makehuman_data = "../shared/makehuman";
  std::string out = "out/bench/analyze";
  bool quick = false;
  uint64_t seed = 1;
};

// The sizes of one run.
struct Plan {
  int varying_subjects, postures, standard_subjects, generalization_meshes, specificity_shapes,
      repose_pairs, dressed_subjects, specificity_samples;
};

// The mean distance (metres) of `a`'s vertices to `b`'s after the rigid motion that best maps
// `a` onto `b`.
double AlignedMeanDistance(const Vertices& a, const Vertices& b) {
  return (AlignedOnto(a, b) - b).rowwise().norm().mean();
}

// Runs f(i) for i in [0, n) on two threads, counting them on `progress`; the first error wins.
absl::Status ParallelForStatus(int n, const std::function<absl::Status(int)>& f,
                               ProgressDisplay& progress) {
  std::mutex mu;
  absl::Status first;
  std::atomic<int64_t> done{0};
  ParallelFor(n, 2, [&](int i) {
    absl::Status s = f(i);
    progress.Update(++done);
    if (s.ok()) return;
    std::lock_guard<std::mutex> lock(mu);
    if (first.ok()) first = s;
  });
  return first;
}

// A small pose of the arms: each shoulder and elbow DOF within ±0.1 rad of rest (inside limits).
BodyParams SmallArmVariation(const Skeleton& skeleton, std::mt19937_64& rng) {
  BodyParams p;
  p.body_pose = Eigen::VectorXd::Zero(skeleton.NumPoseDofs());
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  for (const char* name : {"l_upper_arm", "r_upper_arm", "l_forearm", "r_forearm"}) {
    const int j = skeleton.FindJoint(name);
    if (j < 0) continue;
    const Joint& joint = skeleton.joint(j);
    for (size_t d = 0; d < joint.dofs.size(); ++d)
      p.body_pose[skeleton.DofOffset(j) + static_cast<int>(d)] =
          std::clamp(u(rng), joint.dofs[d].min_angle, joint.dofs[d].max_angle);
  }
  return p;
}

// Joints (kNumHumanParts by 3) as linear functions of the body's vertices, learned on rest bodies:
// each joint a weighted sum of the 40 vertices nearest its template position, weights summing to
// 1 (so the regressor moves with the body), least squares with a small ridge towards equal
// weights.
struct JointRegressor {
  std::vector<std::vector<int>> vertices;
  std::vector<Eigen::VectorXd> weights;

  static JointRegressor Learn(const std::vector<MakeHumanBody>& bodies,
                              const MakeHumanBody& templ) {
    constexpr int kNear = 40;
    constexpr double kRidge = 1e-4;
    JointRegressor r;
    for (int p = 0; p < kNumHumanParts; ++p) {
      std::vector<std::pair<double, int>> d;
      for (Eigen::Index v = 0; v < templ.vertices.rows(); ++v)
        d.emplace_back((templ.vertices.row(v) - templ.joints.row(p)).squaredNorm(),
                       static_cast<int>(v));
      std::partial_sort(d.begin(), d.begin() + kNear, d.end());
      std::vector<int> near;
      for (int k = 0; k < kNear; ++k) near.push_back(d[k].second);
      // w = w0 + N·z, with w0 equal weights and N a basis of the sum-zero vectors.
      const Eigen::VectorXd w0 = Eigen::VectorXd::Constant(kNear, 1.0 / kNear);
      Eigen::MatrixXd basis = Eigen::MatrixXd::Zero(kNear, kNear - 1);
      for (int k = 0; k < kNear - 1; ++k) basis(k, k) = 1, basis(k + 1, k) = -1;
      Eigen::MatrixXd a(3 * bodies.size(), kNear);
      Eigen::VectorXd b(3 * bodies.size());
      for (size_t s = 0; s < bodies.size(); ++s)
        for (int c = 0; c < 3; ++c) {
          for (int k = 0; k < kNear; ++k) a(3 * s + c, k) = bodies[s].vertices(near[k], c);
          b(3 * s + c) = bodies[s].joints(p, c);
        }
      const Eigen::MatrixXd an = a * basis;
      const Eigen::MatrixXd lhs =
          an.transpose() * an + kRidge * Eigen::MatrixXd::Identity(kNear - 1, kNear - 1);
      const Eigen::VectorXd z = lhs.ldlt().solve(an.transpose() * (b - a * w0));
      r.vertices.push_back(near);
      r.weights.push_back(w0 + basis * z);
    }
    return r;
  }

  JointPositions Apply(const Vertices& v) const {
    JointPositions j = JointPositions::Zero(kNumHumanParts, 3);
    for (int p = 0; p < kNumHumanParts; ++p)
      for (size_t k = 0; k < vertices[p].size(); ++k)
        j.row(p) += weights[p][k] * v.row(vertices[p][k]);
    return j;
  }
};

// The seed's Table 1 on a rest body: height, arm length (shoulder to wrist joint, both arms'
// mean), leg length and waist girth, metres.
absl::StatusOr<std::vector<std::pair<std::string, double>>> Table1(const Vertices& v,
                                                                   const Database& templ,
                                                                   const Skeleton& skeleton,
                                                                   const JointRegressor& jr) {
  const JointPositions j = jr.Apply(v);
  absl::StatusOr<BodyMeasurements> m =
      MeasureMesh({v, templ.template_mesh.faces}, templ.face_part, skeleton, j);
  if (!m.ok()) return m.status();
  const auto arm = [&](int shoulder, int elbow, int wrist) {
    return (j.row(shoulder) - j.row(elbow)).norm() + (j.row(elbow) - j.row(wrist)).norm();
  };
  return std::vector<std::pair<std::string, double>>{
      {"height", m->height},
      {"arm_length", 0.5 * (arm(kLeftUpperArm, kLeftForearm, kLeftHand) +
                            arm(kRightUpperArm, kRightForearm, kRightHand))},
      {"leg_length", m->leg_length},
      {"waist_girth", m->waist_girth}};
}

// A loose layer over a rest body: vertices pushed out along their normals by up to 3 cm around
// the waist (a Gaussian of 10 cm about the waist's height on the trunk) and 1.5 cm on the arms.
Vertices Dress(const Vertices& body, const Faces& faces, const std::vector<int>& vertex_part,
               const JointPositions& joints) {
  const Vertices normals = VertexNormals({body, faces});
  const double waist = 0.5 * (joints(kPelvis, 2) + joints(kChest, 2));
  Vertices out = body;
  for (Eigen::Index v = 0; v < body.rows(); ++v) {
    const int p = vertex_part[v];
    double offset = 0;
    if (p == kPelvis || p == kChest) {
      const double dz = (body(v, 2) - waist) / 0.10;
      offset = 0.03 * std::exp(-0.5 * dz * dz);
    } else if (p == kLeftUpperArm || p == kLeftForearm || p == kRightUpperArm ||
               p == kRightForearm) {
      offset = 0.015;
    }
    out.row(v) += offset * normals.row(v);
  }
  return out;
}

int RunBenchAnalyze(const BenchAnalyzeArgs& a) {
  const Clock::time_point t_start = Clock::now();
  if (!std::filesystem::exists(a.makehuman_data + "/3dobjs/base.obj"))
    return Fail(absl::NotFoundError(absl::StrCat(
        "bench analyze: no MakeHuman data at '", a.makehuman_data,
        "' (3dobjs/base.obj); the benchmark's bodies come from it (--makehuman-data)")));
  const Plan plan =
      a.quick ? Plan{24, 4, 24, 6, 6, 3, 3, 100} : Plan{100, 5, 100, 20, 20, 10, 10, 200};
  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec) return Fail(absl::InternalError(absl::StrCat(a.out, ": ", ec.message())));
  auto gen = MakeHumanGenerator::Load(a.makehuman_data);
  if (!gen.ok()) return Fail(gen.status());
  const Database& templ = gen->Template();
  const Faces& faces = templ.template_mesh.faces;
  const int nv = templ.template_mesh.NumVertices();
  const Skeleton& skeleton = gen->TemplateSkeleton();
  const std::vector<int> vertex_part = VertexParts(faces, templ.face_part, nv);

  // The subjects (one random stream per subject, so that the databases do not depend on the
  // threads' order).
  const int subjects = std::max(plan.varying_subjects, plan.standard_subjects);
  std::vector<MakeHumanBody> bodies(subjects);
  std::vector<std::vector<Vertices>> posed(plan.varying_subjects);
  std::vector<Vertices> standard_posture(plan.standard_subjects);
  const Clock::time_point t_gen = Clock::now();
  ProgressDisplay progress("bench analyze: subjects", "subjects", subjects);
  absl::Status gs = ParallelForStatus(
      subjects,
      [&](int s) -> absl::Status {
        std::mt19937_64 rng(a.seed * 1000003 + s);
        absl::StatusOr<MakeHumanBody> body = gen->MakeBody(gen->SampleSubject(rng));
        if (!body.ok()) return body.status();
        bodies[s] = *body;
        if (s < plan.varying_subjects)
          for (int p = 0; p < plan.postures; ++p) {
            absl::StatusOr<Vertices> v = gen->PoseBody(*body, gen->SamplePose(rng));
            if (!v.ok()) return v.status();
            posed[s].push_back(*std::move(v));
          }
        if (s < plan.standard_subjects) {
          absl::StatusOr<MakeHumanPose> pose =
              gen->PoseFromParams(SmallArmVariation(skeleton, rng));
          if (!pose.ok()) return pose.status();
          absl::StatusOr<Vertices> v = gen->PoseBody(*body, *pose);
          if (!v.ok()) return v.status();
          standard_posture[s] = *std::move(v);
        }
        return absl::OkStatus();
      },
      progress);
  if (!gs.ok()) return Fail(gs);
  CoreLog().info("bench analyze: {} subjects generated in {:.1f} s", subjects, Seconds(t_gen));
  Database varying = templ, standard = templ;
  for (int s = 0; s < plan.varying_subjects; ++s)
    for (int p = 0; p < plan.postures; ++p) {
      DatabaseMesh m;
      m.subject = absl::StrCat("mh_", s);
      m.pose = absl::StrCat("sampled_", p);
      m.file = absl::StrCat(m.subject, "/", m.pose);
      m.vertices = posed[s][p];
      varying.meshes.push_back(std::move(m));
    }
  for (int s = 0; s < plan.standard_subjects; ++s) {
    DatabaseMesh m;
    m.subject = absl::StrCat("mh_", s);
    m.pose = "standard";
    m.file = m.subject;
    m.vertices = standard_posture[s];
    standard.meshes.push_back(std::move(m));
  }

  auto topology = LaplaceTopology::Create(faces, nv);
  if (!topology.ok()) return Fail(topology.status());
  ReconstructOptions ro;
  ro.lbfgs_iterations = 50;
  ro.scale_seed = a.seed;
  // Each part's vertices (parts of at least 3).
  std::vector<std::vector<int>> part_members;
  for (int p = 0; p < kNumHumanParts; ++p) {
    std::vector<int> members;
    for (int v = 0; v < nv; ++v)
      if (vertex_part[v] == p) members.push_back(v);
    if (members.size() >= 3) part_members.push_back(std::move(members));
  }
  // Repose (§4.1), one pair at a time so that the time is one reconstruction's.
  std::vector<double> repose(plan.repose_pairs), repose_posture(plan.repose_pairs),
      repose_part(plan.repose_pairs), repose_seconds(plan.repose_pairs);
  progress.Begin("bench analyze: repose", "pairs", plan.repose_pairs);
  for (int pr = 0; pr < plan.repose_pairs; ++pr) {
    progress.Update(pr);
    const int x = (2 * pr) % plan.varying_subjects, t = (2 * pr + 1) % plan.varying_subjects;
    const Vertices& x_posed = posed[x][0];
    const Clock::time_point t0 = Clock::now();
    absl::StatusOr<LocalOffsets> omega = LocalCoordinates(*topology, x_posed);
    if (!omega.ok()) return Fail(omega.status());
    absl::StatusOr<MeanGeodesic> scale =
        MeanGeodesicDistance({x_posed, faces}, ro.scale_sources, a.seed);
    if (!scale.ok()) return Fail(scale.status());
    ReconstructOptions o = ro;
    o.scale = scale->mean;
    absl::StatusOr<ReconstructResult> r = Reconstruct(*topology, *omega, bodies[t].vertices, o);
    if (!r.ok()) return Fail(r.status());
    repose_seconds[pr] = Seconds(t0);
    repose[pr] = AlignedMeanDistance(r->vertices, bodies[x].vertices);
    repose_posture[pr] = AlignedMeanDistance(x_posed, bodies[x].vertices);
    // Part by part, each aligned on its own: the shape without the limbs' placement.
    double part_sum = 0;
    for (const std::vector<int>& members : part_members)
      part_sum += AlignedMeanDistance(r->vertices(members, Eigen::all),
                                      bodies[x].vertices(members, Eigen::all));
    repose_part[pr] = part_sum / std::max<size_t>(part_members.size(), 1);
    if (pr == 0) {
      // X in its posture, T, the reconstruction and X at rest, from the front and the side.
      const Vertices placed = AlignedOnto(r->vertices, bodies[x].vertices);
      PreviewOptions po;
      po.view_width = 200;
      po.view_height = 300;
      po.view_angles_deg = {0, 90};
      if (absl::Status s = WriteMeshPreview(a.out + "/repose.png",
                                            {{x_posed, faces},
                                             {bodies[t].vertices, faces},
                                             {placed, faces},
                                             {bodies[x].vertices, faces}},
                                            {}, po);
          !s.ok())
        return Fail(s);
    }
  }

  AnalysisOptions ao;
  ao.specificity_samples = plan.specificity_samples;
  ao.seed = a.seed;
  const Clock::time_point t_analysis = Clock::now();
  progress.Begin("bench analyze: varying-posture database", "", 0);
  auto av = AnalyzeDatabase(varying, "varying_posture", ao, a.out + "/varying");
  if (!av.ok()) return Fail(av.status());
  const double analysis_seconds = Seconds(t_analysis);
  progress.Begin("bench analyze: standard-posture database", "", 0);
  auto as = AnalyzeDatabase(standard, "standard_posture", ao, a.out + "/standard");
  if (!as.ok()) return Fail(as.status());
  const int m = static_cast<int>(varying.meshes.size());

  // G(10) and S(10) in millimetres.
  constexpr int kK = 10;
  const int k = std::min(kK, av->local.NumComponents());
  std::vector<double> g_local(plan.generalization_meshes), s_local(plan.specificity_shapes);
  progress.Begin("bench analyze: generalization", "meshes", plan.generalization_meshes);
  absl::Status qs = ParallelForStatus(
      plan.generalization_meshes,
      [&](int t) -> absl::Status {
        const int i = t * m / plan.generalization_meshes;
        Eigen::MatrixXd others(m - 1, av->features.local.cols());
        for (int r = 0, o = 0; r < m; ++r)
          if (r != i) others.row(o++) = av->features.local.row(r);
        absl::StatusOr<ShapeSpace> space = LearnShapeSpace(others, k);
        if (!space.ok()) return space.status();
        const Eigen::VectorXd x = space->Project(av->features.local.row(i).transpose(), k);
        ReconstructOptions o = ro;
        o.scale = FeatureScale(x);
        absl::StatusOr<ReconstructResult> r =
            Reconstruct(av->topology, FeatureOffsets(x), varying.meshes[i].vertices, o);
        if (!r.ok()) return r.status();
        g_local[t] = AlignedMeanDistance(r->vertices, varying.meshes[i].vertices);
        return absl::OkStatus();
      },
      progress);
  if (!qs.ok()) return Fail(qs);
  progress.Begin("bench analyze: specificity", "shapes", plan.specificity_shapes);
  qs = ParallelForStatus(
      plan.specificity_shapes,
      [&](int t) -> absl::Status {
        std::mt19937_64 rng(a.seed * 7919 + t);
        std::uniform_real_distribution<double> u(-std::sqrt(3.0), std::sqrt(3.0));
        Eigen::VectorXd w(k);
        for (int c = 0; c < k; ++c) w[c] = u(rng);
        const Eigen::VectorXd x = av->local.FromWeights(w);
        int nearest = 0;
        double best = std::numeric_limits<double>::infinity();
        for (int r = 0; r < m; ++r) {
          const double d = RootMeanSquareDistance(x, av->features.local.row(r).transpose());
          if (d < best) best = d, nearest = r;
        }
        ReconstructOptions o = ro;
        o.scale = std::max(FeatureScale(x), 0.0);
        absl::StatusOr<ReconstructResult> r =
            Reconstruct(av->topology, FeatureOffsets(x), varying.meshes[nearest].vertices, o);
        if (!r.ok()) return r.status();
        s_local[t] = AlignedMeanDistance(r->vertices, varying.meshes[nearest].vertices);
        return absl::OkStatus();
      },
      progress);
  if (!qs.ok()) return Fail(qs);
  const auto mean_mm = [](const std::vector<double>& v) {
    double s = 0;
    for (const double x : v) s += x;
    return 1000 * s / std::max<size_t>(v.size(), 1);
  };

  // The dressed subjects: new subjects, dressed at rest, projected onto 15 components.
  std::vector<MakeHumanBody> rest_bodies(bodies.begin(), bodies.begin() + plan.varying_subjects);
  const JointRegressor jr = JointRegressor::Learn(rest_bodies, gen->TemplateBody());
  json dressed = json::array();
  // Height, arm and leg length (the seed's Table 1 less the waist, which the loose layer covers),
  // and the waist on its own.
  double dressed_sum = 0, dressed_direct_sum = 0, waist_sum = 0, waist_direct_sum = 0;
  int dressed_count = 0, waist_count = 0;
  progress.Begin("bench analyze: dressed subjects", "subjects", plan.dressed_subjects);
  for (int d = 0; d < plan.dressed_subjects; ++d) {
    progress.Update(d);
    std::mt19937_64 rng(a.seed * 104729 + 1000 + d);
    absl::StatusOr<MakeHumanBody> body = gen->MakeBody(gen->SampleSubject(rng));
    if (!body.ok()) return Fail(body.status());
    const Vertices dressed_body =
        Dress(body->vertices, faces, vertex_part, jr.Apply(body->vertices));
    ReconstructOptions o = ro;
    absl::StatusOr<Vertices> estimate =
        ProjectOntoSpace(av->local, av->topology, dressed_body, 15, dressed_body, o);
    if (!estimate.ok()) return Fail(estimate.status());
    // The estimate stands where the dressed body stood (the reconstruction is free to move).
    const Vertices placed = AlignedOnto(*estimate, dressed_body);
    auto truth = Table1(body->vertices, templ, skeleton, jr);
    auto est = Table1(placed, templ, skeleton, jr);
    auto direct = Table1(dressed_body, templ, skeleton, jr);
    if (!truth.ok() || !est.ok() || !direct.ok())
      return Fail(!truth.ok() ? truth.status() : !est.ok() ? est.status() : direct.status());
    json row = {{"subject", d}};
    for (size_t q = 0; q < truth->size(); ++q) {
      const double e = std::abs((*est)[q].second - (*truth)[q].second);
      const double e_direct = std::abs((*direct)[q].second - (*truth)[q].second);
      row[(*truth)[q].first] = {{"truth_m", (*truth)[q].second},
                                {"estimate_m", (*est)[q].second},
                                {"dressed_m", (*direct)[q].second}};
      if ((*truth)[q].first == "waist_girth") {
        waist_sum += e;
        waist_direct_sum += e_direct;
        ++waist_count;
      } else {
        dressed_sum += e;
        dressed_direct_sum += e_direct;
        ++dressed_count;
      }
    }
    row["vertex_error_mm"] = 1000 * AlignedMeanDistance(placed, body->vertices);
    row["dressed_vertex_error_mm"] = 1000 * AlignedMeanDistance(dressed_body, body->vertices);
    dressed.push_back(row);
  }

  const json& rv = av->report;
  const auto q10 = [&](const ShapeSpaceQuality& q, bool g) {
    const QualityCurve& c = g ? q.generalization : q.specificity;
    return c.value.empty() ? 0.0 : 1000 * c.value[std::min<size_t>(kK, c.value.size()) - 1];
  };
  const json out = {
      {"benchmark", "analyze"},
      {"quick", a.quick},
      {"varying_posture", {{"subjects", plan.varying_subjects}, {"postures", plan.postures}}},
      {"standard_posture_subjects", plan.standard_subjects},
      {"vertices", nv},
      {"posture_spread_ratio_local", rv["posture_spread_ratio"]["posture_invariant"]},
      {"posture_spread_ratio_standard", rv["posture_spread_ratio"]["standard"]},
      {"components_95_local", rv["posture_invariant"]["components_95"]},
      {"components_95_standard", rv["standard"]["components_95"]},
      {"standard_posture_components_95_local", as->report["posture_invariant"]["components_95"]},
      {"standard_posture_components_95_standard", as->report["standard"]["components_95"]},
      {"component_posture_change", rv["component_posture_change"]},
      {"standard_posture_component_posture_change", as->report["component_posture_change"]},
      {"generalization_10_local_mm", mean_mm(g_local)},
      {"generalization_10_standard_mm", q10(av->standard_quality, true)},
      {"specificity_10_local_mm", mean_mm(s_local)},
      {"specificity_10_standard_mm", q10(av->standard_quality, false)},
      {"generalization_10_local_rms_m", av->local_quality.generalization.value[k - 1]},
      {"specificity_10_local_rms_m", av->local_quality.specificity.value[k - 1]},
      {"repose_error_mm", mean_mm(repose)},
      {"repose_own_posture_mm", mean_mm(repose_posture)},
      {"repose_part_error_mm", mean_mm(repose_part)},
      {"reconstruction_seconds", mean_mm(repose_seconds) / 1000},
      {"dressed_measurement_error_mm", 1000 * dressed_sum / std::max(dressed_count, 1)},
      {"dressed_direct_measurement_error_mm",
       1000 * dressed_direct_sum / std::max(dressed_count, 1)},
      {"dressed_waist_error_mm", 1000 * waist_sum / std::max(waist_count, 1)},
      {"dressed_direct_waist_error_mm", 1000 * waist_direct_sum / std::max(waist_count, 1)},
      {"dressed", dressed},
      {"analysis_meshes", m},
      {"analysis_seconds", analysis_seconds},
      {"seconds", Seconds(t_start)}};
  if (absl::Status s = WriteJsonFile(a.out + "/bench_analyze.json", out); !s.ok()) return Fail(s);
  std::fprintf(
      stderr,
      "posture spread ratio (within/between, 10 weights): local %.3f  standard %.3f\n"
      "components for 95%%: local %d  standard %d (standard posture: %d, %d)\n"
      "G(10): local %.2f mm  standard %.2f mm   S(10): local %.2f mm  standard %.2f mm\n"
      "repose %.2f mm (part by part %.2f mm; X in its own posture %.2f mm), %.2f s per "
      "reconstruction of %d vertices\n"
      "dressed: height, arm and leg length %.1f mm off (the dressed body itself %.1f mm), waist "
      "%.1f mm (%.1f mm)\n"
      "analysis of %d meshes %.1f s; whole benchmark %.1f s\n",
      out["posture_spread_ratio_local"].get<double>(),
      out["posture_spread_ratio_standard"].get<double>(), out["components_95_local"].get<int>(),
      out["components_95_standard"].get<int>(),
      out["standard_posture_components_95_local"].get<int>(),
      out["standard_posture_components_95_standard"].get<int>(),
      out["generalization_10_local_mm"].get<double>(),
      out["generalization_10_standard_mm"].get<double>(),
      out["specificity_10_local_mm"].get<double>(), out["specificity_10_standard_mm"].get<double>(),
      out["repose_error_mm"].get<double>(), out["repose_part_error_mm"].get<double>(),
      out["repose_own_posture_mm"].get<double>(), out["reconstruction_seconds"].get<double>(), nv,
      out["dressed_measurement_error_mm"].get<double>(),
      out["dressed_direct_measurement_error_mm"].get<double>(),
      out["dressed_waist_error_mm"].get<double>(),
      out["dressed_direct_waist_error_mm"].get<double>(), m, analysis_seconds, Seconds(t_start));
  std::cout << out.dump(2) << "\n";
  return 0;
}

}  // namespace

Command AddBenchAnalyzeCommand(CLI::App& bench) {
  auto a = std::make_shared<BenchAnalyzeArgs>();
  CLI::App* cmd = bench.add_subcommand(
      "analyze",
      "posture-invariant shape analysis on generated MakeHuman bodies: posture invariance, "
      "quality in mm, repose, dressed subjects, time (bench_analyze.json)");
  cmd->add_option("--makehuman-data", a->makehuman_data, "MakeHuman data folder")
      ->capture_default_str();
  cmd->add_option("--out", a->out, "output folder")->capture_default_str();
  cmd->add_flag("--quick", a->quick, "fewer subjects and samples (about 10 minutes here)");
  cmd->add_option("--seed", a->seed, "random seed")->capture_default_str();
  Command c;
  c.app = cmd;
  c.run = [a] { return RunBenchAnalyze(*a); };
  return c;
}

}  // namespace scape::tools
