#include "core/fit/capture.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/body/human_skeleton.h"
#include "core/fit/camera_io.h"
#include "core/fit/silhouette.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

using json = nlohmann::ordered_json;
namespace fs = std::filesystem;

constexpr double kPi = 3.14159265358979323846;

absl::Status Field(bool ok, const std::string& message) {
  return ok ? absl::OkStatus() : absl::InvalidArgumentError("SilhouetteNoise." + message);
}

bool IsMask(const cv::Mat& m) { return !m.empty() && m.type() == CV_8UC1; }

cv::Mat Disk(int radius) {
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
}

// A random pixel among those where `ok(x, y)` holds, or (−1, −1).
template <typename Pred>
cv::Point RandomPixel(int width, int height, std::mt19937_64& rng, Pred ok) {
  std::vector<int> candidates;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      if (ok(x, y)) candidates.push_back(y * width + x);
  if (candidates.empty()) return {-1, -1};
  const int i = std::uniform_int_distribution<int>(0, static_cast<int>(candidates.size()) - 1)(rng);
  return {candidates[i] % width, candidates[i] / width};
}

void Jitter(cv::Mat* mask, double amplitude, double scale, std::mt19937_64& rng) {
  const int w = mask->cols, h = mask->rows;
  const int gw = static_cast<int>(std::ceil(w / scale)) + 2,
            gh = static_cast<int>(std::ceil(h / scale)) + 2;
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  cv::Mat field[2];
  for (cv::Mat& f : field) {
    cv::Mat grid(gh, gw, CV_32F);
    for (int y = 0; y < gh; ++y)
      for (int x = 0; x < gw; ++x) grid.at<float>(y, x) = u(rng);
    cv::resize(grid, f, cv::Size(w, h), 0, 0, cv::INTER_CUBIC);
  }
  cv::Mat map_x(h, w, CV_32F), map_y(h, w, CV_32F);
  const float a = static_cast<float>(amplitude);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      map_x.at<float>(y, x) = x + a * field[0].at<float>(y, x);
      map_y.at<float>(y, x) = y + a * field[1].at<float>(y, x);
    }
  }
  cv::Mat warped;
  cv::remap(*mask, warped, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::threshold(warped, *mask, 127, 255, cv::THRESH_BINARY);
}

void AddBlobs(cv::Mat* mask, const SilhouetteNoise& n, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> radius(n.blob_radius_min_px, n.blob_radius_max_px);
  for (int b = 0; b < n.spurious_blobs; ++b) {
    const double r = radius(rng);
    // Distance of every pixel to the nearest foreground pixel.
    cv::Mat background = 255 - *mask, dist;
    cv::distanceTransform(background, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    const int ri = static_cast<int>(std::ceil(r));
    cv::Point c = RandomPixel(mask->cols, mask->rows, rng, [&](int x, int y) {
      return x >= ri && y >= ri && x < mask->cols - ri && y < mask->rows - ri &&
             dist.at<float>(y, x) > r + 2;
    });
    if (c.x < 0) {
      c = {std::uniform_int_distribution<int>(0, mask->cols - 1)(rng),
           std::uniform_int_distribution<int>(0, mask->rows - 1)(rng)};
    }
    cv::circle(*mask, c, static_cast<int>(std::lround(r)), cv::Scalar(255), cv::FILLED);
  }
}

void EraseRegions(cv::Mat* mask, const SilhouetteNoise& n, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> radius(n.missing_radius_min_px, n.missing_radius_max_px);
  for (int k = 0; k < n.missing_regions; ++k) {
    const double r = radius(rng);
    cv::Mat dist;  // distance of every foreground pixel to the background
    cv::distanceTransform(*mask, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    cv::Point c = RandomPixel(mask->cols, mask->rows, rng,
                              [&](int x, int y) { return dist.at<float>(y, x) > r + 1.5; });
    if (c.x < 0) {
      c = RandomPixel(mask->cols, mask->rows, rng,
                      [&](int x, int y) { return dist.at<float>(y, x) > 0; });
    }
    if (c.x < 0) return;  // nothing left to erase
    cv::circle(*mask, c, static_cast<int>(std::lround(r)), cv::Scalar(0), cv::FILLED);
  }
}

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

json Numbers(const Eigen::VectorXd& v) {
  return json(std::vector<double>(v.data(), v.data() + v.size()));
}

// Reads value[key] as numbers (any count when `count` < 0); errors name `where`.
absl::StatusOr<Eigen::VectorXd> ReadNumbers(const json& value, const std::string& key,
                                            const std::string& where, int count = -1) {
  const auto it = value.find(key);
  if (it == value.end() || !it->is_array())
    return absl::InvalidArgumentError(absl::StrCat(where, ".", key, ": expected an array"));
  if (count >= 0 && static_cast<int>(it->size()) != count)
    return absl::InvalidArgumentError(
        absl::StrCat(where, ".", key, ": expected ", count, " values, got ", it->size()));
  Eigen::VectorXd out(static_cast<Eigen::Index>(it->size()));
  for (size_t i = 0; i < it->size(); ++i) {
    if (!(*it)[i].is_number())
      return absl::InvalidArgumentError(absl::StrCat(where, ".", key, "[", i, "]: not a number"));
    out[static_cast<Eigen::Index>(i)] = (*it)[i].get<double>();
  }
  return out;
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
    const std::string pw = where + ".params";
    if (!p.is_object()) return absl::InvalidArgumentError(pw + ": expected an object");
    BodyParams params;
    SCAPE_ASSIGN_OR_RETURN(params.body_pose, ReadNumbers(p, "body_pose", pw));
    SCAPE_ASSIGN_OR_RETURN(Eigen::VectorXd go, ReadNumbers(p, "global_orient", pw, 3));
    SCAPE_ASSIGN_OR_RETURN(Eigen::VectorXd tr, ReadNumbers(p, "transl", pw, 3));
    params.global_orient = go;
    params.transl = tr;
    out.betas_known = p.contains("betas");
    if (out.betas_known) {
      SCAPE_ASSIGN_OR_RETURN(params.betas, ReadNumbers(p, "betas", pw));
    }
    out.params = std::move(params);
  }
  if (f.contains("joints")) {
    if (!f["joints"].is_object())
      return absl::InvalidArgumentError(where + ".joints: expected an object");
    for (const auto& [name, v] : f["joints"].items()) {
      SCAPE_ASSIGN_OR_RETURN(Eigen::VectorXd x,
                             ReadNumbers(f["joints"], name, where + ".joints", 3));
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

absl::Status SilhouetteNoise::Validate() const {
  SCAPE_RETURN_IF_ERROR(
      Field(dilate_px >= 0 && dilate_px <= 1000, "dilate_px must be in [0, 1000]"));
  SCAPE_RETURN_IF_ERROR(Field(erode_px >= 0 && erode_px <= 1000, "erode_px must be in [0, 1000]"));
  SCAPE_RETURN_IF_ERROR(Field(boundary_jitter_px >= 0 && boundary_jitter_px <= 1000,
                              "boundary_jitter_px must be in [0, 1000]"));
  SCAPE_RETURN_IF_ERROR(Field(jitter_scale_px >= 1 && jitter_scale_px <= 10000,
                              "jitter_scale_px must be in [1, 10000]"));
  SCAPE_RETURN_IF_ERROR(Field(spurious_blobs >= 0 && spurious_blobs <= 10000,
                              "spurious_blobs must be in [0, 10000]"));
  SCAPE_RETURN_IF_ERROR(Field(blob_radius_min_px >= 0.5 &&
                                  blob_radius_max_px >= blob_radius_min_px &&
                                  blob_radius_max_px <= 1000,
                              "blob radius range must satisfy 0.5 <= min <= max <= 1000"));
  SCAPE_RETURN_IF_ERROR(Field(missing_regions >= 0 && missing_regions <= 10000,
                              "missing_regions must be in [0, 10000]"));
  SCAPE_RETURN_IF_ERROR(Field(missing_radius_min_px >= 0.5 &&
                                  missing_radius_max_px >= missing_radius_min_px &&
                                  missing_radius_max_px <= 1000,
                              "missing radius range must satisfy 0.5 <= min <= max <= 1000"));
  SCAPE_RETURN_IF_ERROR(Field(drop_view_probability >= 0 && drop_view_probability < 1,
                              "drop_view_probability must be in [0, 1)"));
  return absl::OkStatus();
}

absl::StatusOr<cv::Mat> ApplyNoise(const cv::Mat& mask, const SilhouetteNoise& noise,
                                   std::mt19937_64& rng) {
  SCAPE_RETURN_IF_ERROR(noise.Validate());
  if (!IsMask(mask)) return absl::InvalidArgumentError("ApplyNoise: the mask must be CV_8UC1");
  cv::Mat out;
  cv::threshold(mask, out, 127, 255, cv::THRESH_BINARY);
  if (noise.dilate_px > 0) cv::dilate(out, out, Disk(noise.dilate_px));
  if (noise.erode_px > 0) cv::erode(out, out, Disk(noise.erode_px));
  if (noise.boundary_jitter_px > 0)
    Jitter(&out, noise.boundary_jitter_px, noise.jitter_scale_px, rng);
  if (noise.missing_regions > 0) EraseRegions(&out, noise, rng);
  if (noise.spurious_blobs > 0) AddBlobs(&out, noise, rng);
  return out;
}

absl::StatusOr<std::vector<std::string>> ChooseDroppedViews(const CameraRig& rig,
                                                            const SilhouetteNoise& noise,
                                                            std::mt19937_64& rng) {
  SCAPE_RETURN_IF_ERROR(noise.Validate());
  std::vector<bool> drop(rig.cameras.size(), false);
  for (const std::string& name : noise.dropped_views) {
    const int i = rig.Find(name);
    if (i < 0)
      return absl::InvalidArgumentError(
          absl::StrCat("SilhouetteNoise.dropped_views: '", name, "' is not a camera of the rig"));
    drop[i] = true;
  }
  std::vector<int> random_drops;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (size_t i = 0; i < drop.size(); ++i) {
    if (drop[i]) continue;
    if (u(rng) < noise.drop_view_probability) {
      drop[i] = true;
      random_drops.push_back(static_cast<int>(i));
    }
  }
  if (!random_drops.empty() && std::all_of(drop.begin(), drop.end(), [](bool b) { return b; })) {
    const int keep =
        std::uniform_int_distribution<int>(0, static_cast<int>(random_drops.size()) - 1)(rng);
    drop[random_drops[keep]] = false;
  }
  std::vector<std::string> names;
  for (size_t i = 0; i < drop.size(); ++i)
    if (drop[i]) names.push_back(rig.cameras[i].name);
  return names;
}

absl::Status WriteGroundTruth(const std::string& path, const CaptureGroundTruth& t) {
  json frames = json::array();
  for (const FrameGroundTruth& f : t.frames) {
    json j = {{"frame", f.frame}};
    if (!f.subject.empty()) j["subject"] = f.subject;
    if (f.params) {
      json p = {{"body_pose", Numbers(f.params->body_pose)},
                {"global_orient", Numbers(f.params->global_orient)},
                {"transl", Numbers(f.params->transl)}};
      if (f.betas_known) p["betas"] = Numbers(f.params->betas);
      j["params"] = std::move(p);
    }
    if (!f.joints.empty()) {
      json joints = json::object();
      for (const auto& [name, x] : f.joints) joints[name] = {x.x(), x.y(), x.z()};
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
  std::ifstream f(path, std::ios::binary);
  if (!f) return absl::NotFoundError(path + ": cannot open");
  std::stringstream ss;
  ss << f.rdbuf();
  json root;
  try {
    root = json::parse(ss.str());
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

absl::StatusOr<MotionKind> ParseMotionKind(const std::string& name) {
  if (name == "walk") return MotionKind::kWalk;
  if (name == "random") return MotionKind::kRandom;
  return absl::InvalidArgumentError(
      absl::StrCat("motion \"", name, "\" is not one of walk, random"));
}

absl::StatusOr<std::vector<BodyParams>> SampleMotion(const Skeleton& skel, MotionKind kind,
                                                     int frames, std::mt19937_64& rng) {
  if (frames < 1) return absl::InvalidArgumentError("motion: frames must be >= 1");
  const int dofs = skel.NumPoseDofs();
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<BodyParams> out(frames);
  for (BodyParams& p : out) p.body_pose = Eigen::VectorXd::Zero(dofs);
  if (kind == MotionKind::kWalk) {
    // Index of (joint, axis) in body_pose, from the names of HumanJoints.
    std::map<std::string, int> index;
    for (const char* side : {"l_", "r_"}) {
      for (const auto& [joint, axis] : std::vector<std::pair<std::string, int>>{
               {"thigh", 0}, {"shin", 0}, {"foot", 0}, {"forearm", 2}}) {
        const std::string name = side + joint;
        const int j = skel.FindJoint(name);
        int found = -1;
        if (j > 0)
          for (size_t d = 0; d < skel.joint(j).dofs.size(); ++d)
            if (skel.joint(j).dofs[d].axis == axis) found = skel.DofOffset(j) + static_cast<int>(d);
        if (found < 0)
          return absl::InvalidArgumentError(
              absl::StrCat("motion walk needs the human skeleton: no joint '", name,
                           "' with an axis-", axis, " DOF"));
        index[absl::StrCat(name, ".", axis)] = found;
      }
      const int shoulder = skel.FindJoint(absl::StrCat(side, "upper_arm"));
      if (shoulder <= 0 || skel.Children(shoulder).empty() || skel.joint(shoulder).dofs.empty())
        return absl::InvalidArgumentError(
            absl::StrCat("motion walk needs the human skeleton: no joint '", side,
                         "upper_arm' with DOFs and a "
                         "child"));
    }
    const int chest = skel.FindJoint("chest");
    int chest_z = -1;
    if (chest > 0)
      for (size_t d = 0; d < skel.joint(chest).dofs.size(); ++d)
        if (skel.joint(chest).dofs[d].axis == 2)
          chest_z = skel.DofOffset(chest) + static_cast<int>(d);
    const double heading = kPi * u(rng), phase0 = 0.5 * (u(rng) + 1) * kWalkCycleFrames;
    const double deg = kPi / 180;
    for (int f = 0; f < frames; ++f) {
      BodyParams& p = out[f];
      const double phase = 2 * kPi * (f + phase0) / kWalkCycleFrames;
      for (int s = 0; s < 2; ++s) {
        const std::string side = s == 0 ? "l_" : "r_";
        const double sign = s == 0 ? -1.0 : 1.0, ph = phase + s * kPi;
        p.body_pose[index[side + "thigh.0"]] = 25 * deg * std::sin(ph);
        p.body_pose[index[side + "shin.0"]] = -30 * deg * (1 + std::cos(ph));
        p.body_pose[index[side + "foot.0"]] = 10 * deg * std::sin(ph);
        // The arm hangs 70° down and swings in the sagittal plane, in body axes whatever the
        // rig's rest pose and shoulder frames (HangingArmAngles).
        const int shoulder = skel.FindJoint(side + "upper_arm");
        const Eigen::VectorXd arm =
            HangingArmAngles(skel, shoulder, 70 * deg, -25 * deg * std::sin(ph));
        p.body_pose.segment(skel.DofOffset(shoulder), arm.size()) = arm;
        p.body_pose[index[side + "forearm.2"]] = sign * 20 * deg * (1 + std::sin(ph));
      }
      if (chest_z >= 0) p.body_pose[chest_z] = 8 * deg * std::sin(phase);
      p.global_orient = Eigen::Vector3d(0, 0, heading);
    }
  } else {
    // Key poses within 60% of each range about its middle, eased in between.
    Eigen::VectorXd mid = Eigen::VectorXd::Zero(dofs), half = Eigen::VectorXd::Zero(dofs);
    for (int j = 1; j < skel.NumJoints(); ++j) {
      for (size_t d = 0; d < skel.joint(j).dofs.size(); ++d) {
        const JointDof& dof = skel.joint(j).dofs[d];
        mid[skel.DofOffset(j) + d] = 0.5 * (dof.min_angle + dof.max_angle);
        half[skel.DofOffset(j) + d] = 0.5 * (dof.max_angle - dof.min_angle);
      }
    }
    const int keys = (frames - 1) / kRandomKeyFrames + 2;
    std::vector<Eigen::VectorXd> key_pose(keys);
    std::vector<double> key_heading(keys);
    double heading = kPi * u(rng);
    for (int k = 0; k < keys; ++k) {
      key_pose[k].resize(dofs);
      for (int d = 0; d < dofs; ++d) key_pose[k][d] = mid[d] + 0.6 * half[d] * u(rng);
      key_heading[k] = heading;
      heading += 0.5 * u(rng);
    }
    for (int f = 0; f < frames; ++f) {
      const int k = f / kRandomKeyFrames;
      const double t = static_cast<double>(f % kRandomKeyFrames) / kRandomKeyFrames;
      const double s = t * t * (3 - 2 * t);
      out[f].body_pose = (1 - s) * key_pose[k] + s * key_pose[k + 1];
      out[f].global_orient =
          Eigen::Vector3d(0, 0, (1 - s) * key_heading[k] + s * key_heading[k + 1]);
    }
  }
  for (BodyParams& p : out) skel.ClampToLimits(&p.body_pose);
  return out;
}

Eigen::Vector3d CaptureVolumeCentre(const CameraRig& rig) {
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Camera& c : rig.cameras) {
    const Eigen::Vector3d d = c.R.row(2).transpose().normalized();
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - d * d.transpose();
    a += p;
    b += p * c.Center();
  }
  Eigen::Vector3d x;
  if (std::abs(a.determinant()) > 1e-9) {
    x = a.inverse() * b;
  } else {  // parallel axes (one camera): 3 m ahead along the mean axis
    Eigen::Vector3d centre = Eigen::Vector3d::Zero(), axis = Eigen::Vector3d::Zero();
    for (const Camera& c : rig.cameras) {
      centre += c.Center();
      axis += c.R.row(2).transpose();
    }
    x = centre / std::max<size_t>(1, rig.cameras.size()) + 3.0 * axis.normalized();
  }
  x.z() = 0;
  return x;
}

Eigen::Vector3d StandingOffset(const Vertices& vertices, const Eigen::Vector3d& centre) {
  if (vertices.rows() == 0) return Eigen::Vector3d::Zero();
  const Eigen::Vector3d mean = vertices.colwise().mean().transpose();
  return Eigen::Vector3d(centre.x() - mean.x(), centre.y() - mean.y(),
                         centre.z() - vertices.col(2).minCoeff());
}

}  // namespace scape
