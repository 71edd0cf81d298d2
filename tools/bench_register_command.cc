// `scape bench register [--quick] --out DIR [--makehuman-data DIR] [--seed S]`: correspondence
// between databases of different topology (seed: kinematic-consensus-correspondence §3.1–§3.2)
// measured against known truth. The source database is MakeHuman's topology: the template subject
// in a set of postures (rest and sampled). The target database is other MakeHuman subjects in
// sampled postures, each remeshed isotropically to about 6,500 vertices, so that its vertices
// share nothing with the source's; where a source vertex belongs on a target is known (that
// subject's own vertex in that posture, projected onto the remeshed surface). Markers are the
// template's farthest-point sample of vertices with, on each target, their true positions (the
// seed places them by hand).
//   pairwise: each target registered (§3.1, the seed's schedule) from its most similar source
//     scan κ(t) (the nearest centred marker vector: the distance in the markers' full PCA space);
//   large posture: each target registered from its least similar source scan;
//   speed: the template registered to one subject remeshed to about 50,000 vertices.
// Correspondence error of a source vertex: the distance between the target point nearest its
// registered position and its true position. Pictures (DIR/*.png): source, target and the result
// coloured by that error (blue 0, red ≥ 20 mm), for the best and the worst pair.
// Prints a summary and writes DIR/bench_register.json.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/databases/makehuman.h"
#include "core/geometry/mesh_ops.h"
#include "core/geometry/mesh_preview.h"
#include "core/geometry/remesh.h"
#include "core/register/nonrigid_registration.h"
#include "core/register/surface_index.h"
#include "core/util/log.h"
#include "core/util/status_macros.h"
#include "tools/command.h"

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
};

struct Plan {
  int subjects, postures_per_subject, source_postures, markers, target_vertices, speed_vertices;
};

// `count` vertices spread over the mesh: farthest-point sampling from vertex 0.
std::vector<int> FarthestPointSample(const Vertices& v, int count) {
  std::vector<int> chosen{0};
  Eigen::VectorXd d = (v.rowwise() - v.row(0)).rowwise().norm();
  while (static_cast<int>(chosen.size()) < count) {
    int far = 0;
    d.maxCoeff(&far);
    chosen.push_back(far);
    d = d.cwiseMin((v.rowwise() - v.row(far)).rowwise().norm());
  }
  return chosen;
}

// The marker vector of a scan: its markers' positions less their centroid, stacked (3·L).
Eigen::VectorXd MarkerFeature(const Vertices& markers) {
  const Vertices c = markers.rowwise() - markers.colwise().mean();
  return Eigen::Map<const Eigen::VectorXd>(c.data(), c.size());
}

// A remeshing of `mesh` to about `vertices` vertices (closed surface: F ≈ 2V, equilateral faces).
absl::StatusOr<TriMesh> RemeshTo(const TriMesh& mesh, int vertices) {
  RemeshOptions o;
  o.target_edge_length = std::sqrt(4 * SurfaceArea(mesh) / (std::sqrt(3.0) * 2 * vertices));
  o.iterations = 8;
  return IsotropicRemesh(mesh, o);
}

struct Target {
  TriMesh mesh;            // remeshed
  Vertices truth;          // #V_source by 3: each source vertex's true point, on `mesh`
  Vertices marker_points;  // L by 3
  std::unique_ptr<SurfaceIndex> index;
  std::string name;
};

struct PairResult {
  int source = 0, target = 0;
  Eigen::VectorXd error;  // per source vertex, metres
  NonrigidResult fit;
};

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

int RunBenchRegister(const BenchRegisterArgs& a) {
  const auto t_start = Clock::now();
  const Plan plan =
      a.quick ? Plan{3, 2, 6, a.markers, 6500, 50000} : Plan{6, 4, 12, a.markers, 6500, 50000};
  auto gen = MakeHumanGenerator::Load(a.makehuman_data);
  if (!gen.ok()) return Fail(gen.status());
  std::filesystem::create_directories(a.out);
  const Faces& faces = gen->Template().template_mesh.faces;
  const MakeHumanBody& templ = gen->TemplateBody();
  const int nv = static_cast<int>(templ.vertices.rows());
  const std::vector<int> marker_vertices = FarthestPointSample(templ.vertices, plan.markers);
  const auto markers_of = [&](const Vertices& v) {
    Vertices m(marker_vertices.size(), 3);
    for (size_t l = 0; l < marker_vertices.size(); ++l) m.row(l) = v.row(marker_vertices[l]);
    return m;
  };

  // Source database: the template subject at rest and in sampled postures.
  std::mt19937_64 rng(a.seed);
  std::vector<Vertices> sources{templ.vertices};
  while (static_cast<int>(sources.size()) < plan.source_postures) {
    auto v = gen->PoseBody(templ, gen->SamplePose(rng));
    if (!v.ok()) return Fail(v.status());
    sources.push_back(*v);
  }

  // Target database: other subjects in sampled postures, remeshed.
  std::vector<Target> targets;
  const auto t_targets = Clock::now();
  for (int s = 0; s < plan.subjects; ++s) {
    auto body = gen->MakeBody(gen->SampleSubject(rng));
    if (!body.ok()) return Fail(body.status());
    for (int p = 0; p < plan.postures_per_subject; ++p) {
      auto posed = gen->PoseBody(*body, gen->SamplePose(rng));
      if (!posed.ok()) return Fail(posed.status());
      auto remeshed = RemeshTo(TriMesh{*posed, faces}, plan.target_vertices);
      if (!remeshed.ok()) return Fail(remeshed.status());
      Target t;
      t.name = absl::StrCat("subject", s, "_posture", p);
      t.mesh = std::move(*remeshed);
      auto index = SurfaceIndex::Build(TargetSurface{t.mesh.vertices, {}, t.mesh.faces}, t.name);
      if (!index.ok()) return Fail(index.status());
      t.index = std::make_unique<SurfaceIndex>(std::move(*index));
      t.truth.resize(nv, 3);
      const Vertices normals = VertexNormals(TriMesh{*posed, faces});
      for (int i = 0; i < nv; ++i) {
        SurfaceMatch m;
        t.index->Closest(posed->row(i).transpose(), normals.row(i).transpose(), 0.0, &m, 16);
        t.truth.row(i) = m.point.transpose();
      }
      t.marker_points = markers_of(*posed);
      targets.push_back(std::move(t));
    }
  }
  CoreLog().info("bench register: {} targets of about {} vertices in {:.1f} s", targets.size(),
                 plan.target_vertices, Seconds(t_targets));

  // κ(t) and the least similar source by marker vectors.
  std::vector<Eigen::VectorXd> source_features;
  for (const Vertices& v : sources) source_features.push_back(MarkerFeature(markers_of(v)));
  NonrigidOptions options;
  options.threads = a.threads;
  options.stages = SeedSchedule();
  for (size_t k = 0; k < options.stages.size(); ++k)
    options.stages[k].iterations = k == 0 ? a.marker_iterations : a.data_iterations;
  const auto register_pair = [&](int s, int t) -> absl::StatusOr<PairResult> {
    std::vector<RegistrationMarker> markers;
    for (size_t l = 0; l < marker_vertices.size(); ++l)
      markers.push_back({marker_vertices[l], targets[t].marker_points.row(l).transpose()});
    PairResult r;
    r.source = s;
    r.target = t;
    SCAPE_ASSIGN_OR_RETURN(
        r.fit, RegisterNonrigid(TriMesh{sources[s], faces}, *targets[t].index, markers, options));
    r.error.resize(nv);
    for (int i = 0; i < nv; ++i) {
      SurfaceMatch m;
      targets[t].index->Closest(r.fit.vertices.row(i).transpose(), Eigen::Vector3d::UnitZ(), -2, &m,
                                16);
      r.error[i] = (m.point - targets[t].truth.row(i).transpose()).norm();
    }
    return r;
  };
  std::vector<PairResult> pairwise, large;
  json pairs = json::array();
  double seconds_sum = 0;
  for (int t = 0; t < static_cast<int>(targets.size()); ++t) {
    const Eigen::VectorXd f = MarkerFeature(targets[t].marker_points);
    int nearest = 0, farthest = 0;
    for (int s = 0; s < static_cast<int>(sources.size()); ++s) {
      const double d = (source_features[s] - f).norm();
      if (d < (source_features[nearest] - f).norm()) nearest = s;
      if (d > (source_features[farthest] - f).norm()) farthest = s;
    }
    for (int which = 0; which < 2; ++which) {
      const int s = which == 0 ? nearest : farthest;
      auto r = register_pair(s, t);
      if (!r.ok()) return Fail(r.status());
      seconds_sum += r->fit.seconds;
      pairs.push_back({{"target", targets[t].name},
                       {"source_posture", s},
                       {"kind", which == 0 ? "nearest" : "large_posture"},
                       {"posture_distance_m", (source_features[s] - f).norm()},
                       {"correspondence_error_mm", 1000 * Mean(r->error)},
                       {"correspondence_error_p95_mm", 1000 * Percentile(r->error, 0.95)},
                       {"scan_distance_rms_mm", 1000 * r->fit.rms_m},
                       {"seconds", r->fit.seconds}});
      CoreLog().info("bench register: {} from source {} ({}): {:.2f} mm (p95 {:.2f}), {:.1f} s",
                     targets[t].name, s, which == 0 ? "nearest" : "large posture",
                     1000 * Mean(r->error), 1000 * Percentile(r->error, 0.95), r->fit.seconds);
      (which == 0 ? pairwise : large).push_back(std::move(*r));
    }
  }
  const auto pooled = [](const std::vector<PairResult>& rs) {
    Eigen::Index n = 0;
    for (const PairResult& r : rs) n += r.error.size();
    Eigen::VectorXd all(n);
    n = 0;
    for (const PairResult& r : rs) {
      all.segment(n, r.error.size()) = r.error;
      n += r.error.size();
    }
    return all;
  };
  const Eigen::VectorXd e_pair = pooled(pairwise), e_large = pooled(large);
  // Mean error per body part (each vertex in the part of its first face), pairwise and large.
  std::vector<int> vertex_part(nv, 0);
  {
    const std::vector<int>& face_part = gen->Template().face_part;
    std::vector<uint8_t> seen(nv, 0);
    for (int f = 0; f < faces.rows(); ++f)
      for (int k = 0; k < 3; ++k)
        if (!seen[faces(f, k)]) seen[faces(f, k)] = 1, vertex_part[faces(f, k)] = face_part[f];
  }
  const auto part_errors = [&](const std::vector<PairResult>& rs) {
    const std::vector<Joint>& joints = gen->Template().joints;
    std::vector<double> sum(joints.size(), 0);
    std::vector<int> count(joints.size(), 0);
    for (const PairResult& r : rs)
      for (int i = 0; i < nv; ++i) sum[vertex_part[i]] += r.error[i], ++count[vertex_part[i]];
    json j = json::object();
    for (size_t p = 0; p < joints.size(); ++p)
      if (count[p] > 0) j[joints[p].name] = 1000 * sum[p] / count[p];
    return j;
  };

  // Pictures of the best and the worst nearest-posture pair: source, target, result by error.
  const auto picture = [&](const PairResult& r, const std::string& file) -> absl::Status {
    PreviewOptions po;
    po.face_heat = {{}, {}, FaceHeat(faces, r.error)};
    return WriteMeshPreview(
        a.out + "/" + file,
        {TriMesh{sources[r.source], faces}, targets[r.target].mesh, TriMesh{r.fit.vertices, faces}},
        {}, po);
  };
  const auto by_error = [](const PairResult& x, const PairResult& y) {
    return Mean(x.error) < Mean(y.error);
  };
  const auto all_pairs = [&] {
    std::vector<const PairResult*> v;
    for (const auto* set : {&pairwise, &large})
      for (const PairResult& r : *set) v.push_back(&r);
    return v;
  }();
  const PairResult& best = **std::min_element(all_pairs.begin(), all_pairs.end(),
                                              [&](auto* x, auto* y) { return by_error(*x, *y); });
  const PairResult& worst = **std::max_element(all_pairs.begin(), all_pairs.end(),
                                               [&](auto* x, auto* y) { return by_error(*x, *y); });
  if (absl::Status s = picture(best, "best_pair.png"); !s.ok()) return Fail(s);
  if (absl::Status s = picture(worst, "worst_pair.png"); !s.ok()) return Fail(s);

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

  const json out = {
      {"benchmark", "register"},
      {"quick", a.quick},
      {"source_vertices", nv},
      {"source_postures", sources.size()},
      {"targets", targets.size()},
      {"target_vertices_mean",
       [&] {
         double s = 0;
         for (const Target& t : targets) s += t.mesh.NumVertices();
         return s / std::max<size_t>(targets.size(), 1);
       }()},
      {"markers", plan.markers},
      {"pairwise_correspondence_error_mm", 1000 * Mean(e_pair)},
      {"pairwise_correspondence_error_p95_mm", 1000 * Percentile(e_pair, 0.95)},
      {"large_posture_pairwise_correspondence_error_mm", 1000 * Mean(e_large)},
      {"large_posture_pairwise_correspondence_error_p95_mm", 1000 * Percentile(e_large, 0.95)},
      {"part_pairwise_correspondence_error_mm", part_errors(pairwise)},
      {"part_large_posture_pairwise_correspondence_error_mm", part_errors(large)},
      {"pair_seconds_mean", seconds_sum / std::max<size_t>(pairs.size(), 1)},
      {"registration_seconds", speed->seconds},
      {"registration_scan_vertices", dense->NumVertices()},
      {"registration_threads", a.threads},
      {"pairs", pairs},
      {"seconds", Seconds(t_start)}};
  if (absl::Status s = WriteJsonFile(a.out + "/bench_register.json", out); !s.ok()) return Fail(s);
  std::fprintf(stderr,
               "pairwise correspondence: %.2f mm mean, %.2f mm p95 (%zu targets of ~%d vertices, "
               "%d-vertex source)\n"
               "large posture pairs: %.2f mm mean, %.2f mm p95\n"
               "registration of the %d-vertex template to a %d-vertex scan: %.2f s on %d threads\n"
               "whole benchmark %.1f s\n",
               1000 * Mean(e_pair), 1000 * Percentile(e_pair, 0.95), targets.size(),
               plan.target_vertices, nv, 1000 * Mean(e_large), 1000 * Percentile(e_large, 0.95), nv,
               dense->NumVertices(), speed->seconds, a.threads, Seconds(t_start));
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
  cmd->add_option("--data-iterations", a->data_iterations,
                  "iterations of each data stage (alpha 0.5 ... 100)")
      ->capture_default_str();

  Command c;
  c.app = cmd;
  c.run = [a] { return RunBenchRegister(*a); };
  return c;
}

}  // namespace scape::tools
