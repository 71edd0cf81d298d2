#include "core/capture/fit_output.h"

#include <algorithm>
#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/body/bvh.h"
#include "core/capture/fit_json.h"
#include "core/capture/fit_report.h"
#include "core/capture/gltf_export.h"
#include "core/geometry/mesh_io.h"
#include "core/silhouette/silhouette.h"
#include "core/util/file_io.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

}  // namespace

json FitSummaryJson(const std::vector<FrameFitResult>& frames,
                    const std::vector<FrameAccuracy>& accuracy) {
  double seconds = 0, evaluations = 0, tracked_seconds = 0, tracked_evaluations = 0;
  int tracked = 0;
  for (const FrameFitResult& x : frames) {
    seconds += x.seconds;
    evaluations += static_cast<double>(x.evaluations);
    if (!x.tracked) continue;
    ++tracked;
    tracked_seconds += x.seconds;
    tracked_evaluations += static_cast<double>(x.evaluations);
  }
  const double n = std::max<size_t>(1, frames.size());
  const double nt = std::max(1, tracked);
  const int cold = static_cast<int>(frames.size()) - tracked;
  const double nc = std::max(1, cold);
  json j = {{"frames", frames.size()},
            {"seconds_per_frame", seconds / n},
            {"evaluations_per_frame", evaluations / n},
            {"tracked_frames", tracked},
            {"seconds_per_tracked_frame", tracked_seconds / nt},
            {"evaluations_per_tracked_frame", tracked_evaluations / nt},
            {"cold_frames", cold},
            {"seconds_per_cold_frame", (seconds - tracked_seconds) / nc},
            {"evaluations_per_cold_frame", (evaluations - tracked_evaluations) / nc}};
  double p = 0, r = 0;
  for (const FrameFitResult& x : frames) {
    p += x.precision / n;
    r += x.recall / n;
  }
  j["precision"] = p;
  j["recall"] = r;
  if (!frames.empty()) {
    json m = json::object();
    for (const auto& [name, v] : frames.back().measurements) m[name] = v;
    j["measurements"] = m;
  }
  if (!accuracy.empty()) j["accuracy"] = AccuracyToJson(Summarize(accuracy));
  return j;
}

absl::StatusOr<std::unique_ptr<FitOutputWriter>> FitOutputWriter::Create(
    const FitOutputOptions& options) {
  if (options.mesh_format != "ply" && options.mesh_format != "obj")
    return absl::InvalidArgumentError(absl::StrCat(
        "FitOutputOptions.mesh_format: expected ply or obj, got \"", options.mesh_format, "\""));
  if (!(options.fps > 0))
    return absl::InvalidArgumentError(
        absl::StrCat("FitOutputOptions.fps: must be > 0, got ", options.fps));
  std::unique_ptr<FitOutputWriter> w(new FitOutputWriter());
  w->options_ = options;
  if (options.folder.empty()) return w;
  std::error_code ec;
  fs::create_directories(options.folder, ec);
  if (options.meshes) fs::create_directories(fs::path(options.folder) / "meshes", ec);
  if (ec)
    return absl::InternalError(absl::StrCat(options.folder, ": cannot create: ", ec.message()));
  const std::string path = w->Path("frames.jsonl");
  w->jsonl_.open(path);
  if (!w->jsonl_) return absl::InternalError(path + ": cannot write");
  return w;
}

std::string FitOutputWriter::Path(const std::string& name) const {
  return (fs::path(options_.folder) / name).string();
}

absl::Status FitOutputWriter::Add(const FrameFitResult& fit, const TriMesh* mesh,
                                  const std::vector<FitOverlay>& overlays,
                                  const std::optional<FrameAccuracy>& accuracy) {
  if (!options_.folder.empty()) {
    jsonl_ << FrameFitToJson(fit) << "\n";
    if (!jsonl_) return absl::InternalError(Path("frames.jsonl") + ": cannot write");
    if (options_.meshes && mesh != nullptr) {
      SCAPE_RETURN_IF_ERROR(WriteMesh(
          Path(absl::StrFormat("meshes/%06d.%s", fit.frame, options_.mesh_format)), *mesh));
    }
    if (options_.overlays) {
      const fs::path dir =
          fs::path(options_.folder) / "overlays" / absl::StrFormat("%06d", fit.frame);
      std::error_code ec;
      fs::create_directories(dir, ec);
      for (const FitOverlay& o : overlays) {
        const std::string path = (dir / (o.camera + ".png")).string();
        if (!cv::imwrite(path, SilhouetteOverlay(o.fitted, o.observed)))
          return absl::InternalError(path + ": cannot write");
      }
    }
  }
  if (options_.gltf && !options_.folder.empty()) {
    if (mesh == nullptr || (!vertices_.empty() && mesh->NumVertices() != vertices_[0].rows())) {
      all_meshes_ = false;
      vertices_.clear();
    } else if (all_meshes_) {
      if (vertices_.empty()) faces_ = mesh->faces;
      vertices_.push_back(mesh->vertices);
    }
  }
  if (accuracy) accuracy_.push_back(*accuracy);
  frames_.push_back(fit);
  return absl::OkStatus();
}

json SequenceShapeJson(const SequenceShape& shape) {
  json measurements = json::object(), spread = json::object();
  if (shape.measured) {
    for (const auto& [name, v] : MeasurementList(shape.measurements)) measurements[name] = v;
    for (const auto& [name, v] : MeasurementList(shape.spread)) spread[name] = v;
  }
  return {{"frames", shape.frames},
          {"measurements", measurements},
          {"spread", spread},
          {"variation_mm", shape.variation_mm},
          {"variation_sd_mm", shape.variation_sd_mm}};
}

absl::StatusOr<json> FitOutputWriter::Finish(
    const Skeleton* skeleton,
    const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& rest_joints,
    const json& extra) {
  json summary = FitSummaryJson(frames_, accuracy_);
  if (options_.count_failures) summary["failed_frames"] = failed_;
  for (const auto& [key, value] : extra.items()) summary[key] = value;
  if (options_.folder.empty()) return summary;
  if (!jsonl_.flush()) return absl::InternalError(Path("frames.jsonl") + ": cannot write");
  if (options_.bvh && skeleton != nullptr && !frames_.empty()) {
    std::vector<BodyParams> motion;
    motion.reserve(frames_.size());
    for (const FrameFitResult& f : frames_) motion.push_back(f.params);
    SCAPE_RETURN_IF_ERROR(
        WriteBvh(Path("motion.bvh"), *skeleton, rest_joints, motion, 1.0 / options_.fps));
  }
  if (options_.gltf && all_meshes_ && !vertices_.empty()) {
    std::vector<double> times;
    for (const FrameFitResult& f : frames_)
      times.push_back((f.frame - frames_[0].frame) / options_.fps);
    for (size_t k = 1; k < times.size(); ++k)
      if (!(times[k] > times[k - 1])) {  // frames out of order: keyframes one frame apart
        for (size_t i = 0; i < times.size(); ++i) times[i] = i / options_.fps;
        break;
      }
    SCAPE_RETURN_IF_ERROR(WriteAnimatedGlb(Path("motion.glb"), faces_, vertices_, times));
  }
  if (options_.csv && !frames_.empty()) SCAPE_RETURN_IF_ERROR(WriteMeasurementsCsv());
  if (options_.summary) {
    const std::string path = Path("summary.json");
    std::ofstream f(path);
    f << summary.dump(2) << "\n";
    if (!f) return absl::InternalError(path + ": cannot write");
  }
  if (options_.report) SCAPE_RETURN_IF_ERROR(WriteFitReport(options_.folder, frames_, summary));
  return summary;
}

absl::Status FitOutputWriter::WriteMeasurementsCsv() const {
  std::vector<std::string> names;
  for (const FrameFitResult& f : frames_)
    for (const auto& [name, v] : f.measurements)
      if (std::find(names.begin(), names.end(), name) == names.end()) names.push_back(name);
  std::string text = "frame,timestamp_s";
  for (const std::string& n : names) absl::StrAppend(&text, ",", n);
  text += "\n";
  for (const FrameFitResult& f : frames_) {
    absl::StrAppend(&text, f.frame, ",", absl::StrFormat("%.6f", f.timestamp_s));
    for (const std::string& n : names) {
      const auto it = std::find_if(f.measurements.begin(), f.measurements.end(),
                                   [&](const auto& m) { return m.first == n; });
      text += ",";
      if (it != f.measurements.end()) absl::StrAppend(&text, absl::StrFormat("%.6f", it->second));
    }
    text += "\n";
  }
  return WriteFileAtomically(Path("measurements.csv"), text);
}

}  // namespace scape
