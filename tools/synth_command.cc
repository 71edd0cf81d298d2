// `scape synth`: synthetic silhouette captures, in the capture folder format of
// core/capture/capture.h, and `scape synth overlay`: a body over any capture (seed Fig. 5 colours).
//
//   scape synth --out DIR  <source>  [<rig>]  [<noise>]  [--overlays]
//     source: --model M.scape (--params P.json | --motion walk|random --frames N --subjects S)
//             --database DIR [--frames N]
//             --generator procedural|makehuman [--makehuman-data DIR] --subjects S --frames N
//     rig:    --rig rig.json | --intri intri.yml --extri extri.yml
//             | --ring N --radius R --camera-height H --target-height Z --width W --height H --fov
//             D
//     noise:  --dilate --erode --jitter --jitter-scale --blobs --blob-radius --holes --hole-radius
//             --drop-view-probability --drop-views --noise-seed
//   scape synth overlay --capture DIR [--mesh body.ply] [--frame F] --out DIR
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/body/synthesizer.h"
#include "core/camera/rig_io.h"
#include "core/capture/capture.h"
#include "core/capture/fit_json.h"
#include "core/databases/database.h"
#include "core/databases/makehuman.h"
#include "core/databases/procedural_body.h"
#include "core/geometry/mesh_io.h"
#include "core/raster/cpu_rasterizer.h"
#include "core/silhouette/silhouette.h"
#include "core/synth/motion.h"
#include "core/synth/noise.h"
#include "core/util/file_io.h"
#include "core/util/status_macros.h"
#include "proto/model_io.h"
#include "tools/command.h"

namespace scape::tools {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using JointList = std::vector<std::pair<std::string, Eigen::Vector3d>>;

// Generated subjects start from this offset of --seed, so they differ from the subjects of the
// learning databases (which use the seed itself).
constexpr uint64_t kSubjectSeedOffset = 0x5CA9E5EEDull;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

JointList NamedJoints(const Skeleton& skel,
                      const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& joints) {
  JointList out;
  for (int j = 0; j < skel.NumJoints() && j < joints.rows(); ++j)
    out.emplace_back(skel.joint(j).name, joints.row(j).transpose());
  return out;
}

// One body to render, in the world frame before placement.
struct Body {
  Vertices vertices;
  std::optional<BodyParams> params;
  bool betas_known = false;
  JointList joints;
  std::string subject;
  std::optional<double> height_m;  // stature: the rest-pose body's vertical extent
  // Translation kept on top of the standing placement (a --params file's transl).
  Eigen::Vector3d keep_transl = Eigen::Vector3d::Zero();
};

// A sequence of bodies: frames are asked for in order.
struct Source {
  std::string description;
  Faces faces;
  int num_frames = 0;
  std::function<absl::StatusOr<Body>(int)> frame;
};

struct SynthArgs {
  std::string out;
  bool overwrite = false;
  // sources
  std::string model, params_file, database, generator, makehuman_data;
  std::string motion = "walk";
  int frames = 10, subjects = 1;
  uint64_t seed = 1;
  bool no_place = false;
  // rig
  std::string rig, intri, extri;
  int ring = 4, width = 320, height = 240;
  double radius = 3.0, camera_height = 1.5, target_height = 0.9, fov = 60.0;
  // noise
  SilhouetteNoise noise;
  std::vector<double> blob_radius, hole_radius;
  uint64_t noise_seed = 1;
  bool overlays = false;
};

struct OverlayArgs {
  std::string capture, mesh, out;
  int frame = -1;
};

absl::StatusOr<json> ReadJsonFile(const std::string& path) {
  SCAPE_ASSIGN_OR_RETURN(const std::string text, ReadFileBytes(path));
  try {
    return json::parse(text);
  } catch (const json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": cannot parse: ", e.what()));
  }
}

// A list of BodyParams: [{"betas", "body_pose", "global_orient", "transl"}, ...], or a ground
// truth file ({"frames": [{"params": {...}}]}).
absl::StatusOr<std::vector<BodyParams>> ReadParamsFile(const std::string& path, int pose_dofs) {
  SCAPE_ASSIGN_OR_RETURN(json root, ReadJsonFile(path));
  if (root.is_object() && root.contains("frames")) root = root["frames"];
  if (!root.is_array() || root.empty())
    return absl::InvalidArgumentError(path + ": expected a non-empty array of body parameters");
  std::vector<BodyParams> out;
  for (size_t i = 0; i < root.size(); ++i) {
    const std::string where = absl::StrCat(path, ": [", i, "]");
    json p = root[i];
    if (p.is_object() && p.contains("params")) p = p["params"];
    SCAPE_ASSIGN_OR_RETURN(BodyParams b, BodyParamsFromJsonObject(p, where, BodyJsonFields::kAny));
    if (b.body_pose.size() == 0) b.body_pose = Eigen::VectorXd::Zero(pose_dofs);
    out.push_back(std::move(b));
  }
  return out;
}

absl::StatusOr<Source> ModelSource(const SynthArgs& a) {
  SCAPE_ASSIGN_OR_RETURN(ScapeModel loaded, LoadModel(a.model));
  auto model = std::make_shared<const ScapeModel>(std::move(loaded));
  SCAPE_ASSIGN_OR_RETURN(std::unique_ptr<Synthesizer> synth_ptr, Synthesizer::Create(model));
  std::shared_ptr<Synthesizer> synth = std::move(synth_ptr);
  std::vector<BodyParams> params;
  std::vector<std::string> subjects;
  if (!a.params_file.empty()) {
    SCAPE_ASSIGN_OR_RETURN(params, ReadParamsFile(a.params_file, model->skeleton.NumPoseDofs()));
    subjects.assign(params.size(), "");
  } else {
    SCAPE_ASSIGN_OR_RETURN(MotionKind kind, ParseMotionKind(a.motion));
    std::mt19937_64 rng(a.seed + kSubjectSeedOffset);
    std::normal_distribution<double> n01;
    for (int s = 0; s < a.subjects; ++s) {
      Eigen::VectorXd betas(model->NumBetas());
      for (int k = 0; k < betas.size(); ++k) betas[k] = std::clamp(n01(rng), -2.0, 2.0);
      SCAPE_ASSIGN_OR_RETURN(std::vector<BodyParams> motion,
                             SampleMotion(model->skeleton, kind, a.frames, rng));
      for (BodyParams& p : motion) {
        p.betas = betas;
        params.push_back(std::move(p));
        subjects.push_back(absl::StrFormat("model_%03d", s));
      }
    }
  }
  Source src;
  src.description =
      absl::StrCat("model ", a.model,
                   a.params_file.empty() ? " motion " + a.motion : " params " + a.params_file);
  src.faces = model->template_mesh.faces;
  src.num_frames = static_cast<int>(params.size());
  const bool from_file = !a.params_file.empty();
  src.frame = [model, synth, params, subjects, from_file](int i) -> absl::StatusOr<Body> {
    BodyMesh mesh;
    const absl::Status s = synth->Synthesize(params[i], &mesh);
    if (!s.ok()) return absl::InvalidArgumentError(absl::StrCat("body ", i, ": ", s.message()));
    Body b;
    b.vertices = std::move(mesh.vertices);
    b.params = params[i];
    b.betas_known = true;
    b.joints = NamedJoints(model->skeleton, mesh.joints);
    b.subject = subjects[i];
    if (from_file) b.keep_transl = params[i].transl;
    return b;
  };
  return src;
}

absl::StatusOr<Source> DatabaseSource(const SynthArgs& a) {
  SCAPE_ASSIGN_OR_RETURN(Database loaded, ReadDatabase(a.database));
  auto db = std::make_shared<const Database>(std::move(loaded));
  SCAPE_ASSIGN_OR_RETURN(Skeleton skel_value, Skeleton::Create(db->joints));
  auto skel = std::make_shared<const Skeleton>(std::move(skel_value));
  Source src;
  src.description = absl::StrCat("database ", a.database, " (", db->name, ")");
  src.faces = db->template_mesh.faces;
  src.num_frames = static_cast<int>(db->meshes.size());
  if (a.frames > 0) src.num_frames = std::min(src.num_frames, a.frames);
  src.frame = [db, skel](int i) -> absl::StatusOr<Body> {
    const DatabaseMesh& m = db->meshes[i];
    Body b;
    b.vertices = m.vertices;
    b.subject = m.subject;
    if (m.params && m.params->body_pose.size() == skel->NumPoseDofs()) {
      b.params = m.params;
      b.betas_known = false;
      // The template skeleton's joints: exact for the pose set's (template) subject only.
      if (m.set == DatabaseSet::kPose)
        b.joints = NamedJoints(*skel, skel->Pose(*m.params).joint_positions);
    }
    return b;
  };
  return src;
}

absl::StatusOr<Source> ProceduralSource(const SynthArgs& a, MotionKind kind) {
  spdlog::info("synth: building the procedural template (a few seconds)");
  SCAPE_ASSIGN_OR_RETURN(ProceduralBodyGenerator gen_value, ProceduralBodyGenerator::Create());
  auto gen = std::make_shared<const ProceduralBodyGenerator>(std::move(gen_value));
  SCAPE_ASSIGN_OR_RETURN(Skeleton tskel, Skeleton::Create(gen->Template().joints));
  std::mt19937_64 rng(a.seed + kSubjectSeedOffset);
  struct Subject {
    ProceduralSubject body;
    std::shared_ptr<const Skeleton> skeleton;
    std::vector<BodyParams> motion;
  };
  auto subjects = std::make_shared<std::vector<Subject>>();
  for (int s = 0; s < a.subjects; ++s) {
    Subject sub;
    sub.body = gen->MakeSubject(gen->SampleFactors(rng));
    SCAPE_ASSIGN_OR_RETURN(Skeleton sk, Skeleton::Create(sub.body.joints));
    sub.skeleton = std::make_shared<const Skeleton>(std::move(sk));
    SCAPE_ASSIGN_OR_RETURN(sub.motion, SampleMotion(tskel, kind, a.frames, rng));
    subjects->push_back(std::move(sub));
  }
  Source src;
  src.description = absl::StrCat("procedural generator, motion ", a.motion, ", seed ", a.seed);
  src.faces = gen->Template().template_mesh.faces;
  src.num_frames = a.subjects * a.frames;
  const int frames = a.frames;
  src.frame = [gen, subjects, frames](int i) -> absl::StatusOr<Body> {
    const Subject& sub = (*subjects)[i / frames];
    const BodyParams& p = sub.motion[i % frames];
    Body b;
    b.vertices = gen->Pose(sub.body, p);
    b.params = p;
    b.joints = NamedJoints(*sub.skeleton, sub.skeleton->Pose(p).joint_positions);
    b.subject = absl::StrFormat("procedural_%03d", i / frames);
    b.height_m = sub.body.rest.col(2).maxCoeff() - sub.body.rest.col(2).minCoeff();
    return b;
  };
  return src;
}

absl::StatusOr<Source> MakeHumanSource(const SynthArgs& a, MotionKind kind) {
  if (a.makehuman_data.empty())
    return absl::InvalidArgumentError("--generator makehuman needs --makehuman-data DIR");
  SCAPE_ASSIGN_OR_RETURN(MakeHumanGenerator gen_value, MakeHumanGenerator::Load(a.makehuman_data));
  auto gen = std::make_shared<const MakeHumanGenerator>(std::move(gen_value));
  std::mt19937_64 rng(a.seed + kSubjectSeedOffset);
  struct Subject {
    MakeHumanBody body;
    std::shared_ptr<const Skeleton> skeleton;
    std::vector<BodyParams> motion;
  };
  auto subjects = std::make_shared<std::vector<Subject>>();
  for (int s = 0; s < a.subjects; ++s) {
    Subject sub;
    SCAPE_ASSIGN_OR_RETURN(sub.body, gen->MakeBody(gen->SampleSubject(rng)));
    std::vector<Joint> joints = gen->Template().joints;
    for (size_t j = 0; j < joints.size() && static_cast<Eigen::Index>(j) < sub.body.joints.rows();
         ++j)
      joints[j].rest_position = sub.body.joints.row(static_cast<Eigen::Index>(j)).transpose();
    SCAPE_ASSIGN_OR_RETURN(Skeleton sk, Skeleton::Create(joints));
    sub.skeleton = std::make_shared<const Skeleton>(std::move(sk));
    SCAPE_ASSIGN_OR_RETURN(sub.motion, SampleMotion(gen->TemplateSkeleton(), kind, a.frames, rng));
    subjects->push_back(std::move(sub));
  }
  Source src;
  src.description = absl::StrCat("makehuman generator (", a.makehuman_data, "), motion ", a.motion,
                                 ", seed ", a.seed);
  src.faces = gen->Template().template_mesh.faces;
  src.num_frames = a.subjects * a.frames;
  const int frames = a.frames;
  src.frame = [gen, subjects, frames](int i) -> absl::StatusOr<Body> {
    const Subject& sub = (*subjects)[i / frames];
    const BodyParams& p = sub.motion[i % frames];
    SCAPE_ASSIGN_OR_RETURN(MakeHumanPose pose, gen->PoseFromParams(p));
    Body b;
    Vertices joints;
    SCAPE_ASSIGN_OR_RETURN(b.vertices, gen->PoseBody(sub.body, pose, &joints));
    b.params = p;
    b.joints = NamedJoints(*sub.skeleton, joints);  // the generator's, shoulders on the clavicles
    b.subject = absl::StrFormat("makehuman_%03d", i / frames);
    b.height_m = sub.body.vertices.col(2).maxCoeff() - sub.body.vertices.col(2).minCoeff();
    return b;
  };
  return src;
}

absl::StatusOr<Source> MakeSource(const SynthArgs& a) {
  const int given = !a.model.empty() + !a.database.empty() + !a.generator.empty();
  if (given != 1)
    return absl::InvalidArgumentError(
        "give exactly one source: --model M.scape, --database DIR or --generator NAME");
  if (a.frames < 0 || a.frames > 100000)
    return absl::InvalidArgumentError("--frames must be in [0, 100000]");
  if (a.subjects < 1 || a.subjects > 10000)
    return absl::InvalidArgumentError("--subjects must be in [1, 10000]");
  if (!a.params_file.empty() && a.model.empty())
    return absl::InvalidArgumentError("--params needs --model");
  if (!a.database.empty()) return DatabaseSource(a);
  if (a.frames < 1) return absl::InvalidArgumentError("--frames must be >= 1");
  if (!a.model.empty()) return ModelSource(a);
  SCAPE_ASSIGN_OR_RETURN(MotionKind kind, ParseMotionKind(a.motion));
  if (a.generator == "procedural") return ProceduralSource(a, kind);
  if (a.generator == "makehuman") return MakeHumanSource(a, kind);
  return absl::InvalidArgumentError(absl::StrCat(
      "--generator: \"", a.generator, "\" is not a generator (procedural or makehuman)"));
}

absl::StatusOr<CameraRig> MakeRig(const SynthArgs& a) {
  CameraRig rig;
  if (!a.rig.empty()) {
    SCAPE_ASSIGN_OR_RETURN(rig, ReadRigJson(a.rig));
  } else if (!a.intri.empty() || !a.extri.empty()) {
    if (a.intri.empty() || a.extri.empty())
      return absl::InvalidArgumentError("--intri and --extri go together");
    SCAPE_ASSIGN_OR_RETURN(rig, ReadOpenCvRig(a.intri, a.extri, cv::Size(a.width, a.height)));
  } else {
    if (a.ring < 1 || a.ring > 1000)
      return absl::InvalidArgumentError("--ring must be in [1, 1000]");
    if (!(a.radius > 0)) return absl::InvalidArgumentError("--radius must be > 0");
    if (a.width < 1 || a.height < 1 || a.width > kMaxRenderImageSize ||
        a.height > kMaxRenderImageSize)
      return absl::InvalidArgumentError(
          absl::StrCat("--width and --height must be in [1, ", kMaxRenderImageSize, "]"));
    if (!(a.fov > 1 && a.fov < 179)) return absl::InvalidArgumentError("--fov must be in (1, 179)");
    rig = MakeRingRig(a.ring, a.radius, a.camera_height, Eigen::Vector3d(0, 0, a.target_height),
                      a.width, a.height, a.fov);
    SCAPE_RETURN_IF_ERROR(rig.Validate());
  }
  if ((rig.up - Eigen::Vector3d::UnitZ()).norm() > 1e-6)
    return absl::InvalidArgumentError(
        "the rig's up axis must be +Z for synth (bodies stand on z = 0); transform the rig first");
  return rig;
}

// Removes the outputs of an earlier run, or refuses to mix with them.
absl::Status PrepareOutput(const std::string& out, bool overwrite) {
  std::error_code ec;
  for (const char* sub : {"frames", "gt", "overlays"}) {
    const fs::path p = fs::path(out) / sub;
    if (!fs::exists(p, ec)) continue;
    if (!overwrite)
      return absl::InvalidArgumentError(absl::StrCat(
          p.string(), ": exists (an earlier capture); pass --overwrite to replace it"));
    fs::remove_all(p, ec);
    if (ec) return absl::InternalError(absl::StrCat(p.string(), ": cannot remove: ", ec.message()));
  }
  fs::create_directories(fs::path(out) / "gt", ec);
  if (ec) return absl::InternalError(absl::StrCat(out, ": cannot create: ", ec.message()));
  return absl::OkStatus();
}

absl::Status WriteImage(const std::string& path, const cv::Mat& image) {
  std::error_code ec;
  fs::create_directories(fs::path(path).parent_path(), ec);
  try {
    if (cv::imwrite(path, image, {cv::IMWRITE_PNG_COMPRESSION, 1})) return absl::OkStatus();
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat(path, ": cannot write: ", e.what()));
  }
  return absl::InternalError(path + ": cannot write");
}

bool TouchesBorder(const cv::Mat& m) {
  return cv::countNonZero(m.row(0)) + cv::countNonZero(m.row(m.rows - 1)) +
             cv::countNonZero(m.col(0)) + cv::countNonZero(m.col(m.cols - 1)) >
         0;
}

absl::StatusOr<json> RunSynth(SynthArgs a) {
  const auto t0 = Clock::now();
  if (a.out.empty()) return absl::InvalidArgumentError("--out DIR is required");
  if (!a.blob_radius.empty()) {
    if (a.blob_radius.size() != 2) return absl::InvalidArgumentError("--blob-radius takes MIN,MAX");
    a.noise.blob_radius_min_px = a.blob_radius[0];
    a.noise.blob_radius_max_px = a.blob_radius[1];
  }
  if (!a.hole_radius.empty()) {
    if (a.hole_radius.size() != 2) return absl::InvalidArgumentError("--hole-radius takes MIN,MAX");
    a.noise.missing_radius_min_px = a.hole_radius[0];
    a.noise.missing_radius_max_px = a.hole_radius[1];
  }
  SCAPE_RETURN_IF_ERROR(a.noise.Validate());
  SCAPE_ASSIGN_OR_RETURN(CameraRig rig, MakeRig(a));
  {
    std::mt19937_64 probe(0);
    SCAPE_RETURN_IF_ERROR(ChooseDroppedViews(rig, a.noise, probe).status());
  }
  SCAPE_ASSIGN_OR_RETURN(Source src, MakeSource(a));
  SCAPE_ASSIGN_OR_RETURN(std::unique_ptr<CpuRasterizer> renderer, CpuRasterizer::Create());
  SCAPE_RETURN_IF_ERROR(PrepareOutput(a.out, a.overwrite));
  SCAPE_RETURN_IF_ERROR(WriteCaptureRig(a.out, rig));
  const Eigen::Vector3d centre = CaptureVolumeCentre(rig);
  const auto t1 = Clock::now();

  CaptureGroundTruth truth;
  truth.source = src.description;
  truth.template_vertices = 0;
  truth.noise = a.noise;
  truth.noise_seed = a.noise_seed;
  double body_s = 0, render_s = 0, noise_s = 0, write_s = 0;
  int dropped_total = 0, truncated = 0, empty_views = 0;
  std::vector<cv::Mat> clean;
  for (int i = 0; i < src.num_frames; ++i) {
    const auto f0 = Clock::now();
    SCAPE_ASSIGN_OR_RETURN(Body body, src.frame(i));
    if (!a.no_place) {
      const Eigen::Vector3d d = StandingOffset(body.vertices, centre + body.keep_transl);
      body.vertices.rowwise() += d.transpose();
      for (auto& [name, x] : body.joints) x += d;
      if (body.params) body.params->transl += d;
    }
    truth.template_vertices = static_cast<int>(body.vertices.rows());
    const auto f1 = Clock::now();
    RenderStats stats;
    SCAPE_RETURN_IF_ERROR(renderer->Render(body.vertices, src.faces, rig.cameras, &clean, &stats));
    const auto f2 = Clock::now();
    FrameGroundTruth gt;
    gt.frame = i;
    gt.noise_seed = SplitMix64(a.noise_seed + static_cast<uint64_t>(i));
    std::mt19937_64 rng(gt.noise_seed);
    SCAPE_ASSIGN_OR_RETURN(gt.dropped_views, ChooseDroppedViews(rig, a.noise, rng));
    std::vector<cv::Mat> noisy(rig.cameras.size());
    for (int c = 0; c < rig.NumCameras(); ++c) {
      if (TouchesBorder(clean[c])) ++truncated;
      if (cv::countNonZero(clean[c]) == 0) ++empty_views;
      if (std::find(gt.dropped_views.begin(), gt.dropped_views.end(), rig.cameras[c].name) !=
          gt.dropped_views.end())
        continue;
      SCAPE_ASSIGN_OR_RETURN(noisy[c], ApplyNoise(clean[c], a.noise, rng));
    }
    dropped_total += static_cast<int>(gt.dropped_views.size());
    const auto f3 = Clock::now();
    SCAPE_RETURN_IF_ERROR(WriteCaptureFrame(a.out, rig, i, noisy));
    gt.vertices_file = absl::StrFormat("gt/%06d.ply", i);
    SCAPE_RETURN_IF_ERROR(
        WritePly((fs::path(a.out) / gt.vertices_file).string(), TriMesh{body.vertices, src.faces}));
    if (a.overlays) {
      for (int c = 0; c < rig.NumCameras(); ++c) {
        const cv::Mat observed =
            noisy[c].empty() ? cv::Mat::zeros(clean[c].size(), CV_8UC1) : noisy[c];
        SCAPE_RETURN_IF_ERROR(
            WriteImage((fs::path(a.out) / "overlays" / absl::StrFormat("%06d", i) /
                        (rig.cameras[c].name + ".png"))
                           .string(),
                       SilhouetteOverlay(clean[c], observed)));
      }
    }
    gt.subject = body.subject;
    gt.params = body.params;
    gt.betas_known = body.betas_known;
    gt.joints = std::move(body.joints);
    gt.height_m = body.height_m;
    truth.frames.push_back(std::move(gt));
    const auto f4 = Clock::now();
    body_s += Seconds(f0, f1);
    render_s += Seconds(f1, f2);
    noise_s += Seconds(f2, f3);
    write_s += Seconds(f3, f4);
  }
  SCAPE_RETURN_IF_ERROR(WriteGroundTruth((fs::path(a.out) / "ground_truth.json").string(), truth));
  if (truncated > 0)
    spdlog::warn(
        "synth: the body touches the image border in {} of {} views (move the cameras "
        "back or widen --fov)",
        truncated, src.num_frames * rig.NumCameras());
  if (empty_views > 0) spdlog::warn("synth: {} views see no body at all", empty_views);
  const double total = Seconds(t0, Clock::now());
  const double n = std::max(1, src.num_frames);
  return json{{"capture", a.out},
              {"source", src.description},
              {"frames", src.num_frames},
              {"cameras", rig.NumCameras()},
              {"image_size", {rig.cameras[0].width, rig.cameras[0].height}},
              {"template_vertices", truth.template_vertices},
              {"faces", src.faces.rows()},
              {"dropped_views", dropped_total},
              {"views_touching_border", truncated},
              {"empty_views", empty_views},
              {"seconds",
               {{"setup", Seconds(t0, t1)},
                {"bodies", body_s},
                {"render", render_s},
                {"noise", noise_s},
                {"write", write_s},
                {"total", total}}},
              {"ms_per_frame",
               {{"bodies", 1e3 * body_s / n},
                {"render", 1e3 * render_s / n},
                {"noise", 1e3 * noise_s / n},
                {"write", 1e3 * write_s / n}}}};
}

absl::StatusOr<json> RunOverlay(const OverlayArgs& a) {
  if (a.capture.empty() || a.out.empty())
    return absl::InvalidArgumentError("synth overlay needs --capture DIR and --out DIR");
  SCAPE_ASSIGN_OR_RETURN(Capture cap, ReadCapture(a.capture, /*load_masks=*/true));
  if (cap.frames.empty()) return absl::InvalidArgumentError(a.capture + ": no frames");
  const CaptureFrame* frame = &cap.frames[0];
  if (a.frame >= 0) {
    frame = nullptr;
    for (const CaptureFrame& f : cap.frames)
      if (f.frame == a.frame) frame = &f;
    if (frame == nullptr)
      return absl::InvalidArgumentError(absl::StrCat(a.capture, ": no frame ", a.frame));
  }
  std::string mesh_path = a.mesh;
  if (mesh_path.empty() && cap.ground_truth) {
    for (const FrameGroundTruth& g : cap.ground_truth->frames)
      if (g.frame == frame->frame && !g.vertices_file.empty())
        mesh_path = (fs::path(a.capture) / g.vertices_file).string();
  }
  if (mesh_path.empty())
    return absl::InvalidArgumentError("--mesh is required (the capture has no ground truth mesh)");
  SCAPE_ASSIGN_OR_RETURN(TriMesh mesh, ReadMesh(mesh_path));
  SCAPE_ASSIGN_OR_RETURN(std::unique_ptr<CpuRasterizer> renderer, CpuRasterizer::Create());
  std::vector<cv::Mat> rendered;
  SCAPE_RETURN_IF_ERROR(renderer->Render(mesh.vertices, mesh.faces, cap.rig.cameras, &rendered));
  json views = json::array();
  cv::Mat scratch;
  for (int c = 0; c < cap.rig.NumCameras(); ++c) {
    const Camera& cam = cap.rig.cameras[c];
    const bool dropped = frame->masks[c].empty();
    const cv::Mat observed =
        dropped ? cv::Mat::zeros(rendered[c].size(), CV_8UC1) : frame->masks[c];
    const std::string path = (fs::path(a.out) / (cam.name + ".png")).string();
    SCAPE_RETURN_IF_ERROR(WriteImage(path, SilhouetteOverlay(rendered[c], observed)));
    json v = {{"camera", cam.name}, {"overlay", path}, {"dropped", dropped}};
    if (!dropped) {
      const SilhouetteScore s =
          ScoreSilhouette(rendered[c], ObservedSilhouette::FromMask(observed), {}, &scratch);
      v["precision"] = s.precision;
      v["recall"] = s.recall;
      v["cost"] = s.cost;
    }
    views.push_back(std::move(v));
  }
  return json{
      {"capture", a.capture}, {"frame", frame->frame}, {"mesh", mesh_path}, {"views", views}};
}

}  // namespace

Command AddSynthCommand(CLI::App& app) {
  auto args = std::make_shared<SynthArgs>();
  auto oargs = std::make_shared<OverlayArgs>();
  Command c;
  CLI::App* s = app.add_subcommand(
      "synth",
      "render a synthetic silhouette capture (rig.json, frames/<frame>/<camera>.png, "
      "ground_truth.json, gt/<frame>.ply) from a model, a database or a body generator");
  c.app = s;
  s->require_subcommand(0, 1);
  s->add_option("--out", args->out, "capture folder to write");
  s->add_flag("--overwrite", args->overwrite, "replace the frames of an earlier capture in --out");
  // Sources.
  s->add_option("--model", args->model,
                "source: a SCAPE model (.scape), with --params or --motion");
  s->add_option("--params", args->params_file,
                "JSON list of body parameters {betas, body_pose, global_orient, transl} (or a "
                "ground_truth.json) for --model; transl is kept on top of the placement");
  s->add_option("--database", args->database, "source: a database folder, one frame per mesh");
  s->add_option("--generator", args->generator,
                "source: fresh subjects from a body generator: procedural or makehuman");
  s->add_option("--makehuman-data", args->makehuman_data, "MakeHuman data folder");
  s->add_option("--motion", args->motion, "sampled motion: walk or random")->capture_default_str();
  s->add_option("--frames", args->frames,
                "frames per subject (a database: most meshes to render, 0 = all)")
      ->capture_default_str();
  s->add_option("--subjects", args->subjects, "subjects (each with --frames frames)")
      ->capture_default_str();
  s->add_option("--seed", args->seed, "seed of subjects and motions")->capture_default_str();
  s->add_flag("--no-place", args->no_place,
              "render bodies where they are instead of standing them on z = 0 at the volume's "
              "centre");
  // Rig.
  s->add_option("--rig", args->rig, "rig file (rig.json)");
  s->add_option("--intri", args->intri, "OpenCV intri.yml (with --extri)");
  s->add_option("--extri", args->extri, "OpenCV extri.yml (with --intri)");
  s->add_option("--ring", args->ring, "generated rig: cameras on a ring")->capture_default_str();
  s->add_option("--radius", args->radius, "ring radius, metres")->capture_default_str();
  s->add_option("--camera-height", args->camera_height, "camera height, metres")
      ->capture_default_str();
  s->add_option("--target-height", args->target_height, "height the cameras look at, metres")
      ->capture_default_str();
  s->add_option("--width", args->width, "image width, pixels")->capture_default_str();
  s->add_option("--height", args->height, "image height, pixels")->capture_default_str();
  s->add_option("--fov", args->fov, "horizontal field of view, degrees")->capture_default_str();
  // Noise.
  s->add_option("--dilate", args->noise.dilate_px, "dilate masks by a disk, pixels");
  s->add_option("--erode", args->noise.erode_px, "erode masks by a disk, pixels");
  s->add_option("--jitter", args->noise.boundary_jitter_px,
                "boundary jitter amplitude (smooth random warp), pixels");
  s->add_option("--jitter-scale", args->noise.jitter_scale_px,
                "correlation length of the jitter, pixels")
      ->capture_default_str();
  s->add_option("--blobs", args->noise.spurious_blobs, "spurious blobs per view");
  s->add_option("--blob-radius", args->blob_radius, "blob radius range MIN,MAX, pixels (2,6)")
      ->delimiter(',');
  s->add_option("--holes", args->noise.missing_regions, "missing regions (holes) per view");
  s->add_option("--hole-radius", args->hole_radius, "hole radius range MIN,MAX, pixels (2,5)")
      ->delimiter(',');
  s->add_option("--drop-view-probability", args->noise.drop_view_probability,
                "probability of dropping each view in a frame (never all)");
  s->add_option("--drop-views", args->noise.dropped_views, "cameras dropped in every frame")
      ->delimiter(',');
  s->add_option("--noise-seed", args->noise_seed, "seed of the noise")->capture_default_str();
  s->add_flag("--overlays", args->overlays,
              "also write overlays/<frame>/<camera>.png: the clean body over the noisy masks "
              "(yellow both, red image only, blue body only)");

  CLI::App* o = s->add_subcommand(
      "overlay",
      "draw a body over a capture's masks (yellow both, red image only, blue body only) and print "
      "per-view precision and recall");
  o->add_option("--capture", oargs->capture, "capture folder (rig.json, frames/)")->required();
  o->add_option("--mesh", oargs->mesh,
                "body mesh (.ply/.obj, world frame; default: the frame's ground truth mesh)");
  o->add_option("--frame", oargs->frame, "frame number (default: the first)");
  o->add_option("--out", oargs->out, "folder for <camera>.png")->required();

  c.run = [args, oargs, o] {
    auto out = *o ? RunOverlay(*oargs) : RunSynth(*args);
    if (!out.ok())
      return Fail(out.status(), {absl::StatusCode::kInvalidArgument, absl::StatusCode::kNotFound});
    std::cout << out->dump(2) << "\n";
    return 0;
  };
  return c;
}

}  // namespace scape::tools
