#include "core/capture/capture_import.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <regex>
#include <set>
#include <utility>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_replace.h"
#include "core/camera/rig_io.h"
#include "core/camera/rig_transforms.h"
#include "core/capture/capture.h"
#include "core/util/file_io.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// An image size that no camera has: marks a camera whose size comes from its first picture.
constexpr int kSizeFromPictures = 1 << 20;

// ---------------------------------------------------------------------------------------------
// Path patterns.

// A path pattern with `{camera}` and, optionally, `{frame}` / `{frame:0Nd}`.
struct PathPattern {
  std::string flag;  // the option it came from, for errors ("--masks")
  std::string text;
  bool has_frame = false;

  static absl::StatusOr<PathPattern> Parse(const std::string& flag, const std::string& text,
                                           bool frame_allowed) {
    PathPattern p{flag, text, false};
    bool camera = false;
    for (size_t i = text.find('{'); i != std::string::npos; i = text.find('{', i + 1)) {
      const size_t end = text.find('}', i);
      if (end == std::string::npos)
        return absl::InvalidArgumentError(absl::StrCat(flag, ": unclosed '{' in '", text, "'"));
      const std::string token = text.substr(i + 1, end - i - 1);
      if (token == "camera") {
        camera = true;
      } else if (token == "frame" || std::regex_match(token, std::regex("frame:0[1-9]d"))) {
        if (!frame_allowed)
          return absl::InvalidArgumentError(absl::StrCat(flag, ": {frame} has no place here"));
        p.has_frame = true;
      } else {
        return absl::InvalidArgumentError(
            absl::StrCat(flag, ": unknown placeholder {", token,
                         "} (expected {camera}, {frame} or {frame:0Nd}, e.g. {frame:06d})"));
      }
    }
    if (!camera)
      return absl::InvalidArgumentError(
          absl::StrCat(flag, ": the pattern needs {camera} where the camera's name goes"));
    return p;
  }

  std::string ForCamera(const std::string& camera) const {
    return absl::StrReplaceAll(text, {{"{camera}", camera}});
  }

  // The files matching the pattern for `camera`, by frame number (pattern without {frame}: one
  // file, frame `single_frame`, when it exists).
  std::map<int, std::string> List(const std::string& camera, int single_frame) const {
    std::map<int, std::string> found;
    const std::string path = ForCamera(camera);
    std::error_code ec;
    if (!has_frame) {
      if (fs::is_regular_file(path, ec)) found[single_frame] = path;
      return found;
    }
    // The regular expression of the whole path: literal text escaped, the first frame token a
    // group, later ones a back-reference to it.
    std::string re;
    bool first_token = true;
    size_t first_token_at = std::string::npos;
    for (size_t i = 0; i < path.size();) {
      if (path.compare(i, 6, "{frame") == 0) {
        const size_t end = path.find('}', i);
        const std::string token = path.substr(i + 1, end - i - 1);
        if (first_token) {
          first_token_at = i;
          re += token == "frame" ? "(\\d+)" : absl::StrCat("(\\d{", token.substr(7, 1), "})");
          first_token = false;
        } else {
          re += "\\1";
        }
        i = end + 1;
        continue;
      }
      const char c = path[i++];
      if (std::string_view("\\^$.|?*+()[]{}").find(c) != std::string_view::npos) re += '\\';
      re += c;
    }
    // Walk from the deepest folder above the first frame token, as deep as the pattern goes.
    const size_t slash = path.rfind('/', first_token_at);
    const fs::path root =
        slash == std::string::npos ? fs::path(".") : fs::path(path.substr(0, slash));
    const std::string rest = slash == std::string::npos ? path : path.substr(slash + 1);
    const int depth = static_cast<int>(std::count(rest.begin(), rest.end(), '/'));
    if (!fs::is_directory(root, ec)) return found;
    const std::regex matcher(re);
    for (auto it = fs::recursive_directory_iterator(root, ec);
         !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
      if (it.depth() > depth) {
        it.disable_recursion_pending();
        continue;
      }
      if (!it->is_regular_file(ec)) continue;
      const std::string candidate = slash == std::string::npos
                                        ? it->path().lexically_relative(".").string()
                                        : it->path().string();
      std::smatch m;
      if (!std::regex_match(candidate, m, matcher)) continue;
      const std::string digits = m[1].str();
      if (digits.size() > 9) continue;
      found.emplace(std::stoi(digits), candidate);
    }
    return found;
  }
};

// ---------------------------------------------------------------------------------------------
// The calibration in its file's frame.

struct FileCalibration {
  std::string format;  // "text", "opencv", "pose2sim", "rig.json"
  std::vector<Camera> cameras;
  std::optional<Eigen::Vector3d> stated_up;  // when the file states the up direction
  bool states_units = false;                 // metres by the format's convention
  bool states_origin = false;                // the file's origin is meaningful
};

bool ExtriStatesUp(const std::string& extri) {
  try {
    cv::FileStorage fs(extri, cv::FileStorage::READ);
    const cv::FileNode node = fs["up"];
    return !node.empty() && !node.isNone();
  } catch (const cv::Exception&) {
    return false;
  }
}

absl::StatusOr<FileCalibration> ReadCalibration(const CaptureImportOptions& o) {
  FileCalibration cal;
  const std::string& path = o.calibration;
  const std::string ext = fs::path(path).extension().string();
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    return absl::NotFoundError(absl::StrCat(path, ": no such calibration file"));
  const cv::Size size =
      o.width > 0 ? cv::Size(o.width, o.height) : cv::Size(kSizeFromPictures, kSizeFromPictures);
  if (!o.extri.empty() || ext == ".yml" || ext == ".yaml" || ext == ".xml") {
    if (o.extri.empty())
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": an OpenCV intrinsics file needs its extrinsics (--extri)"));
    SCAPE_ASSIGN_OR_RETURN(CameraRig rig, ReadOpenCvRig(path, o.extri, size));
    cal.format = "opencv";
    cal.cameras = std::move(rig.cameras);
    if (ExtriStatesUp(o.extri)) cal.stated_up = rig.up;
    cal.states_units = true;
    cal.states_origin = true;
  } else if (ext == ".toml" || ext == ".json") {
    // Both state the world: up, metres, origin.
    SCAPE_ASSIGN_OR_RETURN(CameraRig rig,
                           ext == ".toml" ? ReadPose2SimRig(path) : ReadRigJson(path));
    cal.format = ext == ".toml" ? "pose2sim" : "rig.json";
    cal.cameras = std::move(rig.cameras);
    cal.stated_up = rig.up;
    cal.states_units = cal.states_origin = true;
  } else {
    SCAPE_ASSIGN_OR_RETURN(cal.cameras, ReadProjectionCameras(path));
    cal.format = "text";
    for (Camera& c : cal.cameras) {
      c.width = size.width;
      c.height = size.height;
    }
  }
  return cal;
}

// ---------------------------------------------------------------------------------------------
// Pictures.

enum class SourceKind { kMasks, kImages, kVideos };

const char* SourceName(SourceKind k) {
  switch (k) {
    case SourceKind::kMasks:
      return "masks";
    case SourceKind::kImages:
      return "images";
    case SourceKind::kVideos:
      return "videos";
  }
  return "";
}

absl::StatusOr<cv::Mat> ReadImage(const std::string& path) {
  cv::Mat image;
  try {
    image = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", e.what()));
  }
  if (image.empty()) return absl::InvalidArgumentError(path + ": not a readable image");
  return image;
}

// An 8-bit picture of 1 or 3 channels (4: alpha dropped; 16-bit: scaled down).
cv::Mat To8Bit(const cv::Mat& image) {
  cv::Mat out = image;
  if (out.depth() == CV_16U) out.convertTo(out, CV_8U, 1.0 / 257.0);
  if (out.channels() == 4) cv::cvtColor(out, out, cv::COLOR_BGRA2BGR);
  return out;
}

// Where one camera's pictures come from.
struct CameraSource {
  std::map<int, std::string> files;  // masks, images: frame → file
  std::string video;                 // videos: the file
  cv::Mat plate;                     // images, videos: the background plate (8-bit)
};

// The mask of a picture (its size already checked): thresholded when the pictures are masks,
// else segmented against the camera's background plate. `what` names it in errors.
absl::StatusOr<cv::Mat> MaskOf(const cv::Mat& picture, SourceKind kind, const CameraSource& source,
                               const CaptureImportOptions& o, const std::string& what) {
  if (kind == SourceKind::kMasks) {
    cv::Mat mask = ThresholdSilhouette(picture, o.threshold);
    if (o.invert) cv::bitwise_not(mask, mask);
    return mask;
  }
  const cv::Mat frame = To8Bit(picture);
  if (frame.channels() != source.plate.channels() || frame.size() != source.plate.size())
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": ", frame.cols, "x", frame.rows, " with ", frame.channels(),
                     " channels, but the background plate is ", source.plate.cols, "x",
                     source.plate.rows, " with ", source.plate.channels()));
  auto mask = SubtractBackground(frame, source.plate, o.background);
  if (!mask.ok()) return Prefixed(what, mask.status());
  return *mask;
}

absl::Status CheckSize(const cv::Mat& picture, Camera* camera, const std::string& what) {
  if (camera->width == kSizeFromPictures) {
    camera->width = picture.cols;
    camera->height = picture.rows;
    return absl::OkStatus();
  }
  if (picture.cols != camera->width || picture.rows != camera->height)
    return absl::InvalidArgumentError(absl::StrCat(what, ": ", picture.cols, "x", picture.rows,
                                                   ", but the camera is calibrated for ",
                                                   camera->width, "x", camera->height));
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------------
// The world frame.

// The point nearest every camera's optical axis (least squares), file frame.
Eigen::Vector3d NearestToAxes(const std::vector<Camera>& cameras) {
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Camera& c : cameras) {
    const Eigen::Vector3d d = c.cam_from_world.rotation.row(2).transpose();
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - d * d.transpose();
    A += P;
    b += P * c.Center();
  }
  return A.ldlt().solve(b);
}

// The first frame's visual hull, carved twice: over a cube about the cameras' common target, then
// over the first hull's bounds.
absl::StatusOr<std::vector<Eigen::Vector3d>> FirstFrameHull(const CameraRig& rig,
                                                            const std::vector<cv::Mat>& masks,
                                                            int frame, double* voxel) {
  const Eigen::Vector3d target = NearestToAxes(rig.cameras);
  std::vector<double> distances;
  for (const Camera& c : rig.cameras) distances.push_back((c.Center() - target).norm());
  std::nth_element(distances.begin(), distances.begin() + distances.size() / 2, distances.end());
  const double half = 0.75 * distances[distances.size() / 2];
  std::vector<Eigen::Vector3d> hull =
      CarveVisualHull(rig, masks, target.array() - half, target.array() + half, 48, voxel);
  if (hull.empty())
    return absl::InvalidArgumentError(absl::StrCat(
        "frame ", frame,
        ": the silhouettes have no common 3D region (the visual hull is empty): check that the "
        "calibration's cameras and the pictures correspond, and the calibration's units"));
  Eigen::Vector3d lo = hull[0], hi = hull[0];
  for (const Eigen::Vector3d& p : hull) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double margin = 2 * *voxel;
  return CarveVisualHull(rig, masks, lo.array() - margin, hi.array() + margin, 96, voxel);
}

json SimilarityJson(const Similarity3& s) {
  json r = json::array();
  for (int i = 0; i < 9; ++i) r.push_back(s.rotation(i / 3, i % 3));
  return json{{"scale", s.scale},
              {"rotation", r},
              {"translation", {s.translation.x(), s.translation.y(), s.translation.z()}}};
}

std::string OriginName(CaptureImportOptions::Origin o) {
  switch (o) {
    case CaptureImportOptions::Origin::kFile:
      return "file";
    case CaptureImportOptions::Origin::kFloor:
      return "floor under the subject";
    case CaptureImportOptions::Origin::kCameras:
      return "cameras' centroid";
  }
  return "";
}

// ---------------------------------------------------------------------------------------------

// Fills the EasyMocap folder's calibration and pattern into a copy of the options.
absl::StatusOr<CaptureImportOptions> ResolveEasyMocap(CaptureImportOptions o) {
  if (o.easymocap.empty()) return o;
  const fs::path dir = o.easymocap;
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    return absl::NotFoundError(absl::StrCat(o.easymocap, ": no such EasyMocap folder"));
  if (!o.calibration.empty())
    return absl::InvalidArgumentError("--easymocap holds its calibration: give no --calibration");
  o.calibration = (dir / "intri.yml").string();
  o.extri = (dir / "extri.yml").string();
  for (const std::string& f : {o.calibration, o.extri})
    if (!fs::is_regular_file(f, ec))
      return absl::NotFoundError(absl::StrCat(f, ": missing from the EasyMocap folder"));
  if (!o.masks.empty() || !o.images.empty() || !o.videos.empty()) return o;
  // The pictures' extension: that of the first file under <dir>/<sub>/<some camera>/.
  const auto first_extension = [&](const fs::path& sub) -> std::string {
    for (const auto& cam : fs::directory_iterator(sub, ec)) {
      if (!cam.is_directory()) continue;
      for (const auto& f : fs::directory_iterator(cam.path(), ec))
        if (f.is_regular_file()) return f.path().extension().string();
    }
    return "";
  };
  if (fs::is_directory(dir / "mask", ec)) {
    const std::string ext = first_extension(dir / "mask");
    if (ext.empty()) return absl::NotFoundError(absl::StrCat((dir / "mask").string(), ": empty"));
    o.masks = (dir / "mask" / ("{camera}/{frame}" + ext)).string();
  } else if (fs::is_directory(dir / "images", ec)) {
    const std::string ext = first_extension(dir / "images");
    if (ext.empty()) return absl::NotFoundError(absl::StrCat((dir / "images").string(), ": empty"));
    o.images = (dir / "images" / ("{camera}/{frame}" + ext)).string();
    if (o.backgrounds.empty()) {
      for (const char* e : {".png", ".jpg", ".jpeg", ".bmp"}) {
        for (const auto& f : fs::directory_iterator(dir / "background", ec)) {
          if (f.path().extension() == e) {
            o.backgrounds = (dir / "background" / (std::string("{camera}") + e)).string();
            break;
          }
        }
        if (!o.backgrounds.empty()) break;
      }
      if (o.backgrounds.empty())
        return absl::NotFoundError(absl::StrCat(
            o.easymocap, ": images/ without background/<camera>.png plates (or --backgrounds)"));
    }
  } else {
    return absl::NotFoundError(
        absl::StrCat(o.easymocap, ": neither mask/ nor images/ (or give --masks / --images)"));
  }
  return o;
}

absl::Status Validate(const CaptureImportOptions& o) {
  if (o.calibration.empty())
    return absl::InvalidArgumentError("no calibration (--calibration or --easymocap)");
  const int sources = !o.masks.empty() + !o.images.empty() + !o.videos.empty();
  if (sources != 1)
    return absl::InvalidArgumentError(
        "give exactly one of --masks, --images and --videos (the silhouettes' source)");
  if ((!o.images.empty() || !o.videos.empty()) && o.backgrounds.empty())
    return absl::InvalidArgumentError(
        "--images and --videos need --backgrounds (a background plate per camera)");
  if (o.step < 1) return absl::InvalidArgumentError("--step: must be >= 1");
  if (o.first >= 0 && o.last >= 0 && o.last < o.first)
    return absl::InvalidArgumentError("the frame range is empty (last < first)");
  if (o.frame < 0) return absl::InvalidArgumentError("--frame: must be >= 0");
  if ((o.width > 0) != (o.height > 0) || o.width < 0 || o.height < 0)
    return absl::InvalidArgumentError("--width and --height: give both, > 0");
  if (o.threshold < 0 || o.threshold > 254)
    return absl::InvalidArgumentError("--mask-threshold: expected 0..254");
  if (!(o.scale > 0 && o.scale <= 1))
    return absl::InvalidArgumentError("--scale: expected a factor in (0, 1]");
  if (o.up && !(o.up->norm() > 0 && o.up->allFinite()))
    return absl::InvalidArgumentError("--up: expected a non-zero direction");
  if (o.unit_scale && !(*o.unit_scale > 0 && std::isfinite(*o.unit_scale)))
    return absl::InvalidArgumentError("--unit-scale: must be > 0");
  if (o.out.empty()) return absl::InvalidArgumentError("--out: no capture folder given");
  return o.background.Validate();
}

bool Kept(int f, int start, const CaptureImportOptions& o) {
  if (o.first >= 0 && f < o.first) return false;
  if (o.last >= 0 && f > o.last) return false;
  return (f - start) % o.step == 0;
}

absl::Status WriteMask(const std::string& path, const cv::Mat& mask) {
  bool ok = false;
  try {
    ok = cv::imwrite(path, mask, {cv::IMWRITE_PNG_COMPRESSION, 1});
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat(path, ": cannot write: ", e.what()));
  }
  return ok ? absl::OkStatus() : absl::InternalError(path + ": cannot write");
}

}  // namespace

std::vector<Eigen::Vector3d> CarveVisualHull(const CameraRig& rig,
                                             const std::vector<cv::Mat>& masks,
                                             const Eigen::Vector3d& box_min,
                                             const Eigen::Vector3d& box_max, int resolution,
                                             double* voxel_size) {
  const Eigen::Vector3d extent = box_max - box_min;
  const double voxel = extent.maxCoeff() / resolution;
  if (voxel_size != nullptr) *voxel_size = voxel;
  const Eigen::Vector3i n = (extent / voxel).array().ceil().cast<int>().cwiseMax(1);
  int views = 0;
  for (const cv::Mat& m : masks) views += !m.empty();
  const int needed = std::max(2, (views + 1) / 2);
  std::vector<Eigen::Vector3d> hull;
  for (int k = 0; k < n.z(); ++k) {
    for (int j = 0; j < n.y(); ++j) {
      for (int i = 0; i < n.x(); ++i) {
        const Eigen::Vector3d x = box_min + voxel * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
        int seen = 0;
        bool inside = true;
        for (size_t c = 0; c < masks.size() && inside; ++c) {
          if (masks[c].empty()) continue;
          const Camera& cam = rig.cameras[c];
          if (cam.Depth(x) <= 0) continue;
          const Eigen::Vector2d uv = cam.Project(x);
          const int u = static_cast<int>(std::lround(uv.x()));
          const int v = static_cast<int>(std::lround(uv.y()));
          if (u < 0 || v < 0 || u >= masks[c].cols || v >= masks[c].rows) continue;
          ++seen;
          inside = masks[c].at<uint8_t>(v, u) != 0;
        }
        if (inside && seen >= needed) hull.push_back(x);
      }
    }
  }
  return hull;
}

absl::StatusOr<nlohmann::json> ImportCapture(const CaptureImportOptions& given) {
  SCAPE_ASSIGN_OR_RETURN(const CaptureImportOptions o, ResolveEasyMocap(given));
  SCAPE_RETURN_IF_ERROR(Validate(o));
  std::error_code ec;
  if (fs::exists(o.out, ec) && !o.overwrite && !fs::is_empty(o.out, ec))
    return absl::AlreadyExistsError(
        absl::StrCat(o.out, ": exists and is not empty (give --overwrite to replace it)"));

  SCAPE_ASSIGN_OR_RETURN(FileCalibration cal, ReadCalibration(o));
  const SourceKind kind = !o.masks.empty()    ? SourceKind::kMasks
                          : !o.images.empty() ? SourceKind::kImages
                                              : SourceKind::kVideos;
  const std::string flag = absl::StrCat("--", SourceName(kind));
  SCAPE_ASSIGN_OR_RETURN(const PathPattern pattern,
                         PathPattern::Parse(flag,
                                            kind == SourceKind::kMasks    ? o.masks
                                            : kind == SourceKind::kImages ? o.images
                                                                          : o.videos,
                                            kind != SourceKind::kVideos));
  std::optional<PathPattern> plates;
  if (kind != SourceKind::kMasks) {
    SCAPE_ASSIGN_OR_RETURN(plates, PathPattern::Parse("--backgrounds", o.backgrounds, false));
  }

  // Each camera's pictures; every camera of the calibration must have some.
  std::vector<CameraSource> sources(cal.cameras.size());
  std::set<int> all_frames;
  for (size_t c = 0; c < cal.cameras.size(); ++c) {
    const std::string& name = cal.cameras[c].name;
    CameraSource& s = sources[c];
    if (kind == SourceKind::kVideos) {
      s.video = pattern.ForCamera(name);
      if (!fs::is_regular_file(s.video, ec))
        return absl::NotFoundError(
            absl::StrCat("camera '", name, "': no video ", s.video, " (", flag, ")"));
    } else {
      s.files = pattern.List(name, o.frame);
      if (s.files.empty())
        return absl::NotFoundError(absl::StrCat("camera '", name, "' of the calibration has no ",
                                                SourceName(kind), ": nothing matches ",
                                                pattern.ForCamera(name)));
      for (const auto& [f, path] : s.files) all_frames.insert(f);
    }
    if (plates) {
      const std::string plate = plates->ForCamera(name);
      auto image = ReadImage(plate);
      if (!image.ok())
        return Prefixed(absl::StrCat("camera '", name, "': background plate"), image.status());
      s.plate = To8Bit(*image);
    }
  }

  // Masks are written under a temporary name as they are made; renamed when all is complete.
  const fs::path out(o.out);
  const fs::path temp = out.parent_path() / (out.filename().string() + ".importing");
  fs::remove_all(temp, ec);
  struct Cleanup {
    fs::path path;
    bool armed = true;
    ~Cleanup() {
      std::error_code e;
      if (armed) fs::remove_all(path, e);
    }
  } cleanup{temp};
  int written = 0;
  const auto write_mask = [&](size_t c, int f, cv::Mat mask) -> absl::Status {
    const Camera small = cal.cameras[c].Scaled(o.scale);
    if (o.scale < 1) {
      cv::Mat resized;
      cv::resize(mask, resized, cv::Size(small.width, small.height), 0, 0, cv::INTER_AREA);
      mask = resized > 127;
    }
    const std::string path = CaptureMaskPath(temp.string(), f, small.name);
    fs::create_directories(fs::path(path).parent_path(), ec);
    if (ec) return absl::InternalError(absl::StrCat(path, ": cannot create: ", ec.message()));
    SCAPE_RETURN_IF_ERROR(WriteMask(path, mask));
    ++written;
    return absl::OkStatus();
  };

  // Videos: the frames are the pictures' indices, known once read. Each video is read once, its
  // masks written as they come; the first kept frame's are held for the world frame.
  const int video_start = o.first >= 0 ? o.first : 0;
  std::vector<std::set<int>> video_frames(cal.cameras.size());
  std::vector<cv::Mat> first_masks(cal.cameras.size());
  if (kind == SourceKind::kVideos) {
    for (size_t c = 0; c < cal.cameras.size(); ++c) {
      const std::string& name = cal.cameras[c].name;
      cv::VideoCapture video;
      try {
        video.open(sources[c].video);
      } catch (const cv::Exception& e) {
        return absl::InvalidArgumentError(absl::StrCat(sources[c].video, ": ", e.what()));
      }
      if (!video.isOpened())
        return absl::InvalidArgumentError(
            absl::StrCat("camera '", name, "': ", sources[c].video, ": not a readable video"));
      cv::Mat picture;
      for (int f = 0; video.read(picture); ++f) {
        if (o.last >= 0 && f > o.last) break;
        all_frames.insert(f);
        if (!Kept(f, video_start, o)) continue;
        const std::string what =
            absl::StrCat("camera '", name, "', frame ", f, " (", sources[c].video, ")");
        SCAPE_RETURN_IF_ERROR(CheckSize(picture, &cal.cameras[c], what));
        SCAPE_ASSIGN_OR_RETURN(cv::Mat mask, MaskOf(picture, kind, sources[c], o, what));
        if (video_frames[c].empty()) first_masks[c] = mask;
        video_frames[c].insert(f);
        SCAPE_RETURN_IF_ERROR(write_mask(c, f, std::move(mask)));
      }
      if (video_frames[c].empty())
        return absl::NotFoundError(absl::StrCat("camera '", name, "': ", sources[c].video,
                                                ": no pictures in the frame range"));
    }
  }
  if (all_frames.empty()) return absl::NotFoundError("no frames");
  const int start = kind == SourceKind::kVideos ? video_start
                    : o.first >= 0              ? o.first
                                                : *all_frames.begin();
  std::vector<int> frames;
  for (const int f : all_frames)
    if (Kept(f, start, o)) frames.push_back(f);
  if (frames.empty())
    return absl::NotFoundError(absl::StrCat("no frame in the range: frames found ",
                                            *all_frames.begin(), "..", *all_frames.rbegin()));

  // One frame's mask of one camera from its picture file (empty: no picture), size checked.
  const auto mask_of = [&](size_t c, int f) -> absl::StatusOr<cv::Mat> {
    const std::string& name = cal.cameras[c].name;
    auto it = sources[c].files.find(f);
    if (it == sources[c].files.end()) return cv::Mat();
    const std::string what = absl::StrCat("camera '", name, "', frame ", f, " (", it->second, ")");
    auto picture = ReadImage(it->second);
    if (!picture.ok())
      return Prefixed(absl::StrCat("camera '", name, "', frame ", f), picture.status());
    SCAPE_RETURN_IF_ERROR(CheckSize(*picture, &cal.cameras[c], what));
    return MaskOf(*picture, kind, sources[c], o, what);
  };
  // A missing picture: an error, or a dropped view.
  json dropped = json::array();
  const auto missing = [&](size_t c, int f) -> absl::Status {
    const std::string& name = cal.cameras[c].name;
    if (!o.allow_missing)
      return absl::NotFoundError(
          absl::StrCat("camera '", name, "', frame ", f, ": no picture (",
                       kind == SourceKind::kVideos ? sources[c].video + " ends earlier"
                                                   : "nothing matches " + pattern.ForCamera(name),
                       "); give --allow-missing to import it as a dropped view"));
    dropped.push_back({{"camera", name}, {"frame", f}});
    return absl::OkStatus();
  };
  if (kind == SourceKind::kVideos) {
    for (size_t c = 0; c < cal.cameras.size(); ++c)
      for (const int f : frames)
        if (!video_frames[c].count(f)) SCAPE_RETURN_IF_ERROR(missing(c, f));
  } else {
    // Masks and images: frame by frame, camera by camera; the first frame's are held.
    for (const int f : frames) {
      for (size_t c = 0; c < cal.cameras.size(); ++c) {
        SCAPE_ASSIGN_OR_RETURN(cv::Mat mask, mask_of(c, f));
        if (mask.empty()) {
          SCAPE_RETURN_IF_ERROR(missing(c, f));
          continue;
        }
        if (f == frames.front()) first_masks[c] = mask;
        SCAPE_RETURN_IF_ERROR(write_mask(c, f, std::move(mask)));
      }
    }
  }

  // The world frame, from the calibration and the first frame's masks.
  for (const Camera& c : cal.cameras)
    if (c.width == kSizeFromPictures)
      return absl::NotFoundError(
          absl::StrCat("camera '", c.name,
                       "': no picture to take its image size from (give --width and "
                       "--height)"));
  CameraRig file_rig;
  file_rig.cameras = cal.cameras;
  SCAPE_RETURN_IF_ERROR(Prefixed(o.calibration, file_rig.Validate()));

  json world;
  Similarity3 sim;
  // Up.
  Eigen::Vector3d up_file;
  if (o.up) {
    up_file = o.up->normalized();
    world["up_method"] = "flag";
  } else if (cal.stated_up) {
    up_file = cal.stated_up->normalized();
    world["up_method"] = "calibration";
  } else {
    SCAPE_ASSIGN_OR_RETURN(const UpEstimate e, EstimateUp(file_rig));
    up_file = e.up;
    world["up_method"] = e.method;
    if (e.method == "camera ring") world["up_ring_to_image_up_deg"] = e.agreement_deg;
    if (!e.snapped_to.empty()) world["up_snapped_to"] = e.snapped_to;
  }
  world["up_in_file"] = {up_file.x(), up_file.y(), up_file.z()};
  sim.rotation =
      Eigen::Quaterniond::FromTwoVectors(up_file, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  // The first frame's hull, in the file's units with z along up.
  double voxel = 0;
  SCAPE_ASSIGN_OR_RETURN(std::vector<Eigen::Vector3d> hull,
                         FirstFrameHull(file_rig, first_masks, frames.front(), &voxel));
  double z_lo = 1e300, z_hi = -1e300;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  for (const Eigen::Vector3d& p : hull) {
    const Eigen::Vector3d q = sim.rotation * p;
    z_lo = std::min(z_lo, q.z() - voxel / 2);
    z_hi = std::max(z_hi, q.z() + voxel / 2);
    centre += q.head<2>();
  }
  centre /= static_cast<double>(hull.size());
  // The floor: a hull reaches below the feet (rays from above graze the feet and meet under them
  // in a cone whose cross-section shrinks downwards), so the floor is the lowest horizontal slice
  // holding at least 3/4 of the largest cross-section of the hull's lowest quarter.
  const int slices = std::max(1, static_cast<int>(std::ceil((z_hi - z_lo) / voxel)));
  std::vector<int> area(slices, 0);
  for (const Eigen::Vector3d& p : hull) {
    const int k = static_cast<int>(((sim.rotation * p).z() - z_lo) / voxel);
    ++area[std::clamp(k, 0, slices - 1)];
  }
  const int quarter = std::max(1, slices / 4);
  const int largest = *std::max_element(area.begin(), area.begin() + quarter);
  double z_floor = z_lo;
  for (int k = 0; k < quarter; ++k) {
    if (4 * area[k] >= 3 * largest) {
      z_floor = z_lo + k * voxel;
      break;
    }
  }
  z_lo = z_floor;
  const double height_file = z_hi - z_lo;
  // Units.
  if (o.unit_scale) {
    sim.scale = *o.unit_scale;
    world["unit_method"] = "flag";
  } else if (cal.states_units) {
    sim.scale = 1.0;
    world["unit_method"] = "calibration (metres)";
  } else {
    // The power of ten nearest (in log) a standing person's 1.7 m.
    double best = 1;
    for (const double s : {1.0, 0.1, 0.01, 0.001})
      if (std::abs(std::log(height_file * s / 1.7)) < std::abs(std::log(height_file * best / 1.7)))
        best = s;
    sim.scale = best;
    world["unit_method"] = "visual hull height";
  }
  world["unit_scale"] = sim.scale;
  world["subject_height_m"] = height_file * sim.scale;
  if (height_file * sim.scale < 0.5 || height_file * sim.scale > 2.6)
    world["warning"] = absl::StrFormat(
        "the first frame's visual hull is %.2f m tall: check the units (--unit-scale)",
        height_file * sim.scale);
  // Origin.
  const CaptureImportOptions::Origin origin =
      o.origin ? *o.origin
               : (cal.states_origin ? CaptureImportOptions::Origin::kFile
                                    : CaptureImportOptions::Origin::kFloor);
  if (origin == CaptureImportOptions::Origin::kFloor) {
    sim.translation = sim.scale * Eigen::Vector3d(-centre.x(), -centre.y(), -z_lo);
  } else if (origin == CaptureImportOptions::Origin::kCameras) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const Camera& cam : file_rig.cameras) c += sim.Apply(cam.Center());
    c /= file_rig.NumCameras();
    sim.translation = Eigen::Vector3d(-c.x(), -c.y(), 0.0);
  }
  world["origin"] = OriginName(origin);
  world["world_from_file"] = SimilarityJson(sim);

  SCAPE_ASSIGN_OR_RETURN(CameraRig rig, TransformRig(file_rig, sim));
  rig.up = Eigen::Vector3d::UnitZ();
  CameraRig scaled = rig;
  for (Camera& c : scaled.cameras) c = c.Scaled(o.scale);
  SCAPE_RETURN_IF_ERROR(Prefixed(o.calibration, scaled.Validate()));

  SCAPE_RETURN_IF_ERROR(WriteCaptureRig(temp.string(), scaled));

  json summary = {{"capture", o.out},
                  {"format", cal.format},
                  {"source", {{"kind", SourceName(kind)}, {"pattern", pattern.text}}},
                  {"cameras", rig.NumCameras()},
                  {"frames",
                   {{"count", frames.size()},
                    {"first", frames.front()},
                    {"last", frames.back()},
                    {"step", o.step}}},
                  {"masks", written},
                  {"dropped_views", dropped},
                  {"width", scaled.cameras[0].width},
                  {"height", scaled.cameras[0].height},
                  {"world", world}};
  SCAPE_RETURN_IF_ERROR(WriteFileBytes((temp / "import.json").string(), summary.dump(1) + "\n"));
  if (fs::exists(out, ec)) fs::remove_all(out, ec);
  if (ec) return absl::InternalError(absl::StrCat(o.out, ": cannot replace: ", ec.message()));
  fs::rename(temp, out, ec);
  if (ec)
    return absl::InternalError(
        absl::StrCat(temp.string(), " → ", o.out, ": cannot rename: ", ec.message()));
  cleanup.armed = false;
  return summary;
}

}  // namespace scape
