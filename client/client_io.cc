#include "client/client_io.h"

#include <algorithm>
#include <filesystem>
#include <map>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/body/bvh.h"
#include "core/camera/rig_io.h"
#include "core/capture/fit_json.h"
#include "core/capture/fit_output.h"
#include "core/geometry/mesh_io.h"
#include "core/silhouette/silhouette.h"
#include "core/util/file_io.h"
#include "core/util/status_macros.h"
#include "proto/service_convert.h"

namespace scape::client {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

bool AllDigits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

}  // namespace

absl::Status SequenceInput::Validate() const {
  if (!capture.empty()) {
    if (!rig.empty() || !intri.empty() || !frames.empty())
      return absl::InvalidArgumentError(
          "--capture: give a capture folder or --rig/--frames, not both");
    return absl::OkStatus();
  }
  if (frames.empty()) return absl::InvalidArgumentError("--capture or --frames: no sequence given");
  if (rig.empty() == intri.empty())
    return absl::InvalidArgumentError(
        "--rig (rig.json) or --intri with --extri: one rig is needed");
  if (intri.empty() != extri.empty())
    return absl::InvalidArgumentError("--intri and --extri go together");
  if (first < 0 || count < 0) return absl::InvalidArgumentError("--first/--count: must be >= 0");
  return absl::OkStatus();
}

absl::StatusOr<CameraRig> ReadRig(const std::string& rig, const std::string& intri,
                                  const std::string& extri) {
  if (!rig.empty()) return ReadRigJson(rig);
  return ReadOpenCvRig(intri, extri);
}

absl::StatusOr<LocalSequence> LoadSequence(const SequenceInput& input) {
  SCAPE_RETURN_IF_ERROR(input.Validate());
  LocalSequence seq;
  std::string frames_dir;
  if (!input.capture.empty()) {
    seq.folder = input.capture;
    SCAPE_ASSIGN_OR_RETURN(seq.rig, ReadRigJson((fs::path(input.capture) / "rig.json").string()));
    frames_dir = (fs::path(input.capture) / "frames").string();
    const fs::path gt = fs::path(input.capture) / "ground_truth.json";
    if (fs::exists(gt)) {
      SCAPE_ASSIGN_OR_RETURN(CaptureGroundTruth truth, ReadGroundTruth(gt.string()));
      seq.ground_truth = std::move(truth);
    }
  } else {
    SCAPE_ASSIGN_OR_RETURN(seq.rig, ReadRig(input.rig, input.intri, input.extri));
    frames_dir = input.frames;
  }
  std::error_code ec;
  if (!fs::is_directory(frames_dir, ec))
    return absl::InvalidArgumentError(absl::StrCat(frames_dir, ": not a folder of frames"));
  std::vector<LocalFrame> frames;
  for (const fs::directory_entry& e : fs::directory_iterator(frames_dir, ec)) {
    const std::string name = e.path().filename().string();
    if (!e.is_directory() || !AllDigits(name) || name.size() > 9) continue;
    LocalFrame f;
    f.index = std::stoi(name);
    bool any = false;
    for (const Camera& c : seq.rig.cameras) {
      const fs::path p = e.path() / (c.name + ".png");
      f.paths.push_back(fs::exists(p) ? p.string() : "");
      any = any || fs::exists(p);
    }
    if (any) frames.push_back(std::move(f));
  }
  if (ec) return absl::InvalidArgumentError(absl::StrCat(frames_dir, ": ", ec.message()));
  std::sort(frames.begin(), frames.end(),
            [](const LocalFrame& a, const LocalFrame& b) { return a.index < b.index; });
  const size_t begin = std::min<size_t>(input.first, frames.size());
  const size_t end =
      input.count > 0 ? std::min<size_t>(begin + input.count, frames.size()) : frames.size();
  seq.frames.assign(frames.begin() + begin, frames.begin() + end);
  if (seq.frames.empty())
    return absl::InvalidArgumentError(absl::StrCat(
        frames_dir,
        ": no frames (folders <frame:06d>/ holding <camera>.png of the rig's cameras)"));
  return seq;
}

absl::StatusOr<v1::Frame> ReadFrame(const LocalSequence& sequence, int i, double fps) {
  const LocalFrame& f = sequence.frames[i];
  v1::Frame out;
  out.set_index(f.index);
  out.set_timestamp_s(fps > 0 ? f.index / fps : 0);
  for (size_t c = 0; c < f.paths.size(); ++c) {
    if (f.paths[c].empty()) continue;
    SCAPE_ASSIGN_OR_RETURN(std::string bytes, ReadFileBytes(f.paths[c]));
    (*out.mutable_views())[sequence.rig.cameras[c].name] = std::move(bytes);
  }
  return out;
}

void OutputOptions::Request(v1::FitOptions* options, bool evaluate) const {
  if (meshes || evaluate) options->set_return_vertices(true);
  if (overlays) options->set_return_silhouettes(true);
  if (bvh) options->set_return_rest_joints(true);
}

absl::StatusOr<std::unique_ptr<ResultWriter>> ResultWriter::Create(const OutputOptions& options,
                                                                   const v1::ModelInfo& info,
                                                                   const LocalSequence* sequence,
                                                                   bool evaluate) {
  std::unique_ptr<ResultWriter> w(new ResultWriter());
  w->options_ = options;
  w->sequence_ = sequence;
  w->evaluate_ = evaluate && sequence != nullptr && sequence->ground_truth.has_value();
  w->model_path_ = info.model_path();
  if (options.NeedsTemplate(w->evaluate_)) {
    if (info.template_faces_size() != 3 * info.faces())
      return absl::InternalError("model info without the template's faces");
    w->faces_.resize(info.faces(), 3);
    for (int f = 0; f < info.faces(); ++f)
      for (int k = 0; k < 3; ++k) w->faces_(f, k) = info.template_faces(3 * f + k);
  }
  if (options.bvh) {
    SCAPE_ASSIGN_OR_RETURN(Skeleton sk, SkeletonFromProto(info));
    w->skeleton_ = std::move(sk);
  }
  FitOutputOptions oo;
  oo.folder = options.out;
  oo.meshes = options.meshes;
  oo.overlays = options.overlays;
  oo.bvh = options.bvh;
  oo.fps = options.fps;
  oo.report = options.report;
  oo.count_failures = true;
  SCAPE_ASSIGN_OR_RETURN(w->output_, FitOutputWriter::Create(oo));
  return w;
}

absl::Status ResultWriter::Add(const v1::FrameResult& result) {
  if (result.has_error()) {
    output_->AddFailure();
    return absl::OkStatus();
  }
  SCAPE_ASSIGN_OR_RETURN(FrameFitResult fit, FrameFitFromProto(result));
  std::optional<TriMesh> mesh;
  if (result.vertices_size() > 0 && faces_.rows() > 0) {
    TriMesh m;
    m.vertices.resize(result.vertices_size() / 3, 3);
    for (int v = 0; v < m.vertices.rows(); ++v)
      for (int k = 0; k < 3; ++k) m.vertices(v, k) = result.vertices(3 * v + k);
    m.faces = faces_;
    mesh = std::move(m);
  }
  std::optional<FrameAccuracy> accuracy;
  if (evaluate_) {
    for (const FrameGroundTruth& g : sequence_->ground_truth->frames) {
      if (g.frame != fit.frame) continue;
      std::optional<Vertices> truth;
      if (!g.vertices_file.empty()) {
        auto t = ReadMesh((fs::path(sequence_->folder) / g.vertices_file).string());
        if (t.ok()) truth = std::move(t->vertices);
      }
      accuracy = CompareFrame(fit, mesh ? &*mesh : nullptr, g, truth ? &*truth : nullptr);
      accuracy_by_frame_[fit.frame] = *accuracy;
      break;
    }
  }
  std::vector<FitOverlay> overlays;
  if (!options_.out.empty() && options_.overlays && sequence_ != nullptr &&
      result.silhouettes_size() > 0) {
    const LocalFrame* local = nullptr;
    for (const LocalFrame& f : sequence_->frames)
      if (f.index == fit.frame) local = &f;
    for (const v1::Silhouette& s : result.silhouettes()) {
      const int c = sequence_->rig.Find(s.camera());
      if (c < 0 || local == nullptr || local->paths[c].empty()) continue;
      const Camera& camera = sequence_->rig.cameras[c];
      SCAPE_ASSIGN_OR_RETURN(cv::Mat observed, LoadSilhouette(local->paths[c], camera));
      SCAPE_ASSIGN_OR_RETURN(cv::Mat fitted,
                             DecodeSilhouette(s.png(), camera, "result silhouette " + s.camera(),
                                              /*require_single_channel=*/true));
      overlays.push_back({s.camera(), std::move(fitted), std::move(observed)});
    }
  }
  SCAPE_RETURN_IF_ERROR(output_->Add(fit, mesh ? &*mesh : nullptr, overlays, accuracy));
  if (result.rest_joints_size() > 0)
    rest_joints_.assign(result.rest_joints().begin(), result.rest_joints().end());
  return absl::OkStatus();
}

std::string ResultWriter::Describe(const v1::FrameResult& r) const {
  if (r.has_error())
    return absl::StrFormat("frame %06d: no fit: %s", r.index(), r.error().message());
  std::string line = absl::StrFormat(
      "frame %06d: precision %.3f recall %.3f cost %.3f, %d evaluations, %.2f s fit after %.2f s "
      "waiting%s%s",
      r.index(), r.precision(), r.recall(), r.cost(), r.evaluations(), r.fit_seconds(),
      r.queue_seconds(), r.tracked() ? ", tracked" : "", r.stopped() ? ", stopped early" : "");
  const auto it = accuracy_by_frame_.find(static_cast<int>(r.index()));
  if (it != accuracy_by_frame_.end()) {
    if (it->second.mpjpe_mm) line += absl::StrFormat(", MPJPE %.1f mm", *it->second.mpjpe_mm);
    if (it->second.vertex_error_mm)
      line += absl::StrFormat(", vertex error %.1f mm", *it->second.vertex_error_mm);
  }
  return line;
}

absl::StatusOr<json> ResultWriter::Finish(const json& extra) {
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> rest;
  if (skeleton_) {
    rest.resize(skeleton_->NumJoints(), 3);
    for (int k = 0; k < skeleton_->NumJoints(); ++k) {
      rest.row(k) = skeleton_->joint(k).rest_position.transpose();
      if (static_cast<int>(rest_joints_.size()) == skeleton_->NumJoints())
        rest.row(k) << rest_joints_[k].x(), rest_joints_[k].y(), rest_joints_[k].z();
    }
  }
  json e = {{"model", model_path_}};
  for (const auto& [key, value] : extra.items()) e[key] = value;
  return output_->Finish(skeleton_ ? &*skeleton_ : nullptr, rest, e);
}

absl::StatusOr<v1::BodyParams> ReadBodyJson(const std::string& path) {
  SCAPE_ASSIGN_OR_RETURN(std::string text, ReadFileBytes(path));
  json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded())  // a JSONL file: its first line
    j = json::parse(text.substr(0, text.find('\n')), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object())
    return absl::InvalidArgumentError(path + ": not a JSON object");
  absl::StatusOr<BodyParams> params = BodyParamsFromJsonObject(j, "", BodyJsonFields::kAny);
  if (!params.ok())
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", params.status().message()));
  v1::BodyParams body;
  BodyParamsToProto(*params, &body);
  return body;
}

}  // namespace scape::client
