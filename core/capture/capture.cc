#include "core/capture/capture.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/body/human_skeleton.h"
#include "core/camera/rig_io.h"
#include "core/capture/fit_json.h"
#include "core/silhouette/silhouette.h"
#include "core/util/file_io.h"
#include "core/util/json.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

using json = nlohmann::ordered_json;
namespace fs = std::filesystem;

bool IsMask(const cv::Mat& m) { return !m.empty() && m.type() == CV_8UC1; }

json NoiseToJson(const SilhouetteNoise& n) {
  return json{{"dilate_px", n.dilate_px},
              {"erode_px", n.erode_px},
              {"boundary_jitter_px", n.boundary_jitter_px},
              {"jitter_scale_px", n.jitter_scale_px},
              {"spurious_blobs", n.spurious_blobs},
              {"blob_radius_px", {n.blob_radius_min_px, n.blob_radius_max_px}},
              {"missing_regions", n.missing_regions},
              {"missing_radius_px", {n.missing_radius_min_px, n.missing_radius_max_px}},
              {"drop_view_probability", n.drop_view_probability},
              {"dropped_views", n.dropped_views}};
}

absl::StatusOr<SilhouetteNoise> NoiseFromJson(const json& j, const std::string& where) {
  SilhouetteNoise n;
  try {
    n.dilate_px = j.value("dilate_px", 0);
    n.erode_px = j.value("erode_px", 0);
    n.boundary_jitter_px = j.value("boundary_jitter_px", 0.0);
    n.jitter_scale_px = j.value("jitter_scale_px", 12.0);
    n.spurious_blobs = j.value("spurious_blobs", 0);
    n.missing_regions = j.value("missing_regions", 0);
    n.drop_view_probability = j.value("drop_view_probability", 0.0);
    if (j.contains("blob_radius_px")) {
      n.blob_radius_min_px = j["blob_radius_px"].at(0).get<double>();
      n.blob_radius_max_px = j["blob_radius_px"].at(1).get<double>();
    }
    if (j.contains("missing_radius_px")) {
      n.missing_radius_min_px = j["missing_radius_px"].at(0).get<double>();
      n.missing_radius_max_px = j["missing_radius_px"].at(1).get<double>();
    }
    if (j.contains("dropped_views"))
      n.dropped_views = j["dropped_views"].get<std::vector<std::string>>();
  } catch (const json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": ", e.what()));
  }
  if (auto s = n.Validate(); !s.ok())
    return absl::InvalidArgumentError(absl::StrCat(where, ": ", s.message()));
  return n;
}

absl::StatusOr<FrameGroundTruth> FrameFromJson(const json& f, const std::string& where) {
  if (!f.is_object()) return absl::InvalidArgumentError(where + ": expected an object");
  FrameGroundTruth out;
  try {
    out.frame = f.at("frame").get<int>();
    out.subject = f.value("subject", "");
    out.vertices_file = f.value("vertices_file", "");
    out.noise_seed = f.value("noise_seed", uint64_t{0});
    if (f.contains("dropped_views"))
      out.dropped_views = f["dropped_views"].get<std::vector<std::string>>();
  } catch (const json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": ", e.what()));
  }
  if (f.contains("params")) {
    const json& p = f["params"];
    SCAPE_ASSIGN_OR_RETURN(
        out.params, BodyParamsFromJsonObject(p, where + ".params", BodyJsonFields::kAllButBetas));
    out.betas_known = p.contains("betas");
  }
  if (f.contains("joints")) {
    if (!f["joints"].is_object())
      return absl::InvalidArgumentError(where + ".joints: expected an object");
    for (const auto& [name, v] : f["joints"].items()) {
      SCAPE_ASSIGN_OR_RETURN(Eigen::VectorXd x, VectorFromJson(v, where + ".joints." + name, {3}));
      out.joints.emplace_back(name, Eigen::Vector3d(x));
    }
  }
  if (f.contains("height_m")) {
    if (!f["height_m"].is_number() || !(f["height_m"].get<double>() > 0))
      return absl::InvalidArgumentError(where + ".height_m: expected a positive number");
    out.height_m = f["height_m"].get<double>();
  }
  return out;
}

absl::Status WriteText(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
  if (!f) return absl::InternalError(path + ": cannot write");
  return absl::OkStatus();
}

bool AllDigits(const std::string& s) {
  return !s.empty() && s.size() <= 9 &&
         std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

}  // namespace

absl::Status WriteGroundTruth(const std::string& path, const CaptureGroundTruth& t) {
  json frames = json::array();
  for (const FrameGroundTruth& f : t.frames) {
    json j = {{"frame", f.frame}};
    if (!f.subject.empty()) j["subject"] = f.subject;
    if (f.params) {
      json p = json::object();
      AddBodyParamsJson(*f.params, &p, f.betas_known);
      j["params"] = std::move(p);
    }
    if (!f.joints.empty()) {
      json joints = json::object();
      for (const auto& [name, x] : f.joints) joints[name] = JsonArray<json>(x);
      j["joints"] = std::move(joints);
    }
    if (!f.vertices_file.empty()) j["vertices_file"] = f.vertices_file;
    if (f.height_m) j["height_m"] = *f.height_m;
    j["dropped_views"] = f.dropped_views;
    j["noise_seed"] = f.noise_seed;
    frames.push_back(std::move(j));
  }
  const json root = {{"format", "scape-capture-ground-truth"},
                     {"format_version", 1},
                     {"source", t.source},
                     {"template_vertices", t.template_vertices},
                     {"noise", NoiseToJson(t.noise)},
                     {"noise_seed", t.noise_seed},
                     {"frames", std::move(frames)}};
  return WriteText(path, root.dump(1) + "\n");
}

absl::StatusOr<CaptureGroundTruth> ReadGroundTruth(const std::string& path) {
  SCAPE_ASSIGN_OR_RETURN(const std::string text, ReadFileBytes(path));
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": cannot parse: ", e.what()));
  }
  if (!root.is_object() || root.value("format", "") != "scape-capture-ground-truth")
    return absl::InvalidArgumentError(path + ": not a capture ground truth (format)");
  CaptureGroundTruth t;
  t.source = root.value("source", "");
  t.template_vertices = root.value("template_vertices", 0);
  t.noise_seed = root.value("noise_seed", uint64_t{0});
  if (root.contains("noise")) {
    auto n = NoiseFromJson(root["noise"], path + ": noise");
    if (!n.ok()) return n.status();
    t.noise = *n;
  }
  if (!root.contains("frames") || !root["frames"].is_array())
    return absl::InvalidArgumentError(path + ": frames: expected an array");
  for (size_t i = 0; i < root["frames"].size(); ++i) {
    auto fr = FrameFromJson(root["frames"][i], absl::StrCat(path, ": frames[", i, "]"));
    if (!fr.ok()) return fr.status();
    t.frames.push_back(std::move(*fr));
  }
  return t;
}

std::string CaptureMaskPath(const std::string& folder, int frame, const std::string& camera) {
  return (fs::path(folder) / "frames" / absl::StrFormat("%06d", frame) / (camera + ".png"))
      .string();
}

absl::Status WriteCaptureRig(const std::string& folder, const CameraRig& rig) {
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec) return absl::InternalError(absl::StrCat(folder, ": cannot create: ", ec.message()));
  return WriteRigJson(rig, (fs::path(folder) / "rig.json").string());
}

absl::Status WriteCaptureFrame(const std::string& folder, const CameraRig& rig, int frame,
                               const std::vector<cv::Mat>& masks) {
  if (frame < 0) return absl::InvalidArgumentError(absl::StrCat("frame ", frame, ": must be >= 0"));
  if (masks.size() != rig.cameras.size())
    return absl::InvalidArgumentError(absl::StrCat("frame ", frame, ": ", masks.size(),
                                                   " masks for ", rig.cameras.size(), " cameras"));
  for (size_t i = 0; i < masks.size(); ++i) {
    const Camera& c = rig.cameras[i];
    if (masks[i].empty()) continue;
    if (!IsMask(masks[i]) || masks[i].cols != c.width || masks[i].rows != c.height)
      return absl::InvalidArgumentError(absl::StrCat(
          "frame ", frame, ", camera '", c.name, "': mask ", masks[i].cols, "x", masks[i].rows,
          " (type ", masks[i].type(), "), expected CV_8UC1 ", c.width, "x", c.height));
  }
  const fs::path dir = fs::path(folder) / "frames" / absl::StrFormat("%06d", frame);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat(dir.string(), ": cannot create: ", ec.message()));
  for (size_t i = 0; i < masks.size(); ++i) {
    const std::string path = CaptureMaskPath(folder, frame, rig.cameras[i].name);
    if (masks[i].empty()) {
      fs::remove(path, ec);
      continue;
    }
    bool ok = false;
    try {
      ok = cv::imwrite(path, masks[i], {cv::IMWRITE_PNG_COMPRESSION, 1});
    } catch (const cv::Exception& e) {
      return absl::InternalError(absl::StrCat(path, ": cannot write: ", e.what()));
    }
    if (!ok) return absl::InternalError(path + ": cannot write");
  }
  return absl::OkStatus();
}

absl::StatusOr<Capture> ReadCapture(const std::string& folder, bool load_masks) {
  Capture cap;
  cap.folder = folder;
  SCAPE_ASSIGN_OR_RETURN(cap.rig, ReadRigJson((fs::path(folder) / "rig.json").string()));
  const fs::path frames_dir = fs::path(folder) / "frames";
  std::error_code ec;
  if (!fs::is_directory(frames_dir, ec))
    return absl::InvalidArgumentError(frames_dir.string() + ": no frames folder");
  std::map<int, fs::path> frame_dirs;
  for (const auto& entry : fs::directory_iterator(frames_dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (!name.empty() && name[0] == '.') continue;
    if (!entry.is_directory() || !AllDigits(name))
      return absl::InvalidArgumentError(absl::StrCat(
          entry.path().string(), ": not a frame folder (expected digits, e.g. 000000)"));
    frame_dirs[std::stoi(name)] = entry.path();
  }
  if (ec) return absl::InternalError(absl::StrCat(frames_dir.string(), ": ", ec.message()));
  for (const auto& [frame, dir] : frame_dirs) {
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
      const fs::path& p = entry.path();
      if (p.extension() != ".png") continue;
      if (cap.rig.Find(p.stem().string()) < 0)
        return absl::InvalidArgumentError(
            absl::StrCat(p.string(), ": '", p.stem().string(), "' is not a camera of the rig"));
    }
    CaptureFrame f;
    f.frame = frame;
    for (const Camera& c : cap.rig.cameras) {
      const fs::path p = dir / (c.name + ".png");
      if (!fs::exists(p, ec)) {
        f.mask_paths.emplace_back();
        f.dropped_views.push_back(c.name);
        if (load_masks) f.masks.emplace_back();
        continue;
      }
      SCAPE_ASSIGN_OR_RETURN(cv::Mat mask, LoadSilhouette(p.string(), c));
      f.mask_paths.push_back(p.string());
      if (load_masks) f.masks.push_back(std::move(mask));
    }
    cap.frames.push_back(std::move(f));
  }
  const fs::path gt = fs::path(folder) / "ground_truth.json";
  if (fs::exists(gt, ec)) {
    SCAPE_ASSIGN_OR_RETURN(cap.ground_truth, ReadGroundTruth(gt.string()));
  }
  return cap;
}

}  // namespace scape
