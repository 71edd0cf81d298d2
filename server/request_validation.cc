#include "server/request_validation.h"

#include <cmath>
#include <cstring>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/silhouette/silhouette.h"

namespace scape::server {
namespace {

absl::Status Bad(const std::string& field, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
}

uint32_t BigEndian32(const std::string& b, size_t at) {
  return (uint32_t(uint8_t(b[at])) << 24) | (uint32_t(uint8_t(b[at + 1])) << 16) |
         (uint32_t(uint8_t(b[at + 2])) << 8) | uint32_t(uint8_t(b[at + 3]));
}

// Reads the PNG header (signature and IHDR) before anything is decoded, so that a wrong size,
// channel count or depth gets a precise message and an oversized image is never inflated.
absl::Status CheckPngHeader(const std::string& png, const Camera& camera,
                            const std::string& field) {
  static const char kSignature[8] = {'\x89', 'P', 'N', 'G', '\r', '\n', '\x1a', '\n'};
  if (png.size() < 8 || std::memcmp(png.data(), kSignature, 8) != 0)
    return Bad(field, "not a PNG (the PNG signature is missing)");
  if (png.size() < 33 || png.compare(12, 4, "IHDR") != 0)
    return Bad(field, "not a decodable PNG (no IHDR chunk)");
  const uint32_t width = BigEndian32(png, 16), height = BigEndian32(png, 20);
  const int depth = uint8_t(png[24]), colour = uint8_t(png[25]);
  if (width != static_cast<uint32_t>(camera.width) ||
      height != static_cast<uint32_t>(camera.height))
    return Bad(field, absl::StrCat("PNG is ", width, "x", height, ", camera ", camera.name, " is ",
                                   camera.width, "x", camera.height));
  int channels = 0;
  const char* kind = "";
  switch (colour) {
    case 0:
      channels = 1;
      break;
    case 2:
      channels = 3;
      break;
    case 3:
      kind = "palette-coloured";
      break;
    case 4:
      channels = 2;
      break;
    case 6:
      channels = 4;
      break;
    default:
      return Bad(field, absl::StrCat("not a decodable PNG (colour type ", colour, ")"));
  }
  if (channels != 1)
    return Bad(field, channels == 0
                          ? absl::StrCat("PNG is ", kind, ", a single-channel mask is needed")
                          : absl::StrCat("PNG is ", channels,
                                         "-channel, a single-channel mask is needed"));
  if (depth != 8)
    return Bad(field, absl::StrCat("PNG is ", depth, "-bit, an 8-bit mask is needed"));
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<DecodedFrame> DecodeFrame(const v1::Frame& frame, const CameraRig& rig,
                                         const std::string& field, int64_t max_image_bytes) {
  DecodedFrame out;
  if (frame.index() < 0 || frame.index() > INT32_MAX)
    return Bad(field + ".index", absl::StrCat(frame.index(), " is not in 0..", INT32_MAX));
  out.index = static_cast<int>(frame.index());
  if (!std::isfinite(frame.timestamp_s()))
    return Bad(field + ".timestamp_s", "not a finite number");
  out.timestamp_s = frame.timestamp_s();
  if (frame.views().empty()) return Bad(field + ".views", "no views");
  out.masks.resize(rig.cameras.size());
  // Check the views in the rig's order so that the first error is the same on every run.
  for (const auto& [name, png] : frame.views())
    if (rig.Find(name) < 0) {
      std::vector<std::string> names;
      for (const Camera& c : rig.cameras) names.push_back(c.name);
      return Bad(
          absl::StrCat(field, ".views[\"", name, "\"]"),
          absl::StrCat("no camera of that name in the rig (", absl::StrJoin(names, ", "), ")"));
    }
  bool any_foreground = false;
  for (int c = 0; c < rig.NumCameras(); ++c) {
    const Camera& camera = rig.cameras[c];
    const auto it = frame.views().find(camera.name);
    if (it == frame.views().end()) continue;
    const std::string f = absl::StrCat(field, ".views[\"", camera.name, "\"]");
    const std::string& png = it->second;
    if (png.empty()) return Bad(f, "empty (send no entry for a dropped view)");
    if (static_cast<int64_t>(png.size()) > max_image_bytes)
      return Bad(f, absl::StrCat(png.size(), " bytes, at most ", max_image_bytes, " are allowed"));
    if (absl::Status s = CheckPngHeader(png, camera, f); !s.ok()) return s;
    absl::StatusOr<cv::Mat> mask =
        DecodeSilhouette(png, camera, f, /*require_single_channel=*/true, /*threshold=*/0);
    if (!mask.ok()) return mask.status();
    any_foreground = any_foreground || cv::countNonZero(*mask) > 0;
    out.masks[c] = std::move(*mask);
    ++out.views;
  }
  if (!any_foreground) return Bad(field + ".views", "no view has a foreground pixel");
  return out;
}

absl::Status CheckLabel(const std::string& label, const std::string& field) {
  if (label.size() > 128) return Bad(field, absl::StrCat(label.size(), " characters, at most 128"));
  for (char c : label)
    if (static_cast<unsigned char>(c) < 0x20) return Bad(field, "contains a control character");
  return absl::OkStatus();
}

absl::Status CheckId(const std::string& id, const std::string& field) {
  if (id.empty()) return Bad(field, "empty");
  if (id.size() > 64) return Bad(field, "longer than 64 characters (not an id this daemon made)");
  return absl::OkStatus();
}

std::string EncodePng(const cv::Mat& mask) {
  std::vector<uchar> buf;
  cv::imencode(".png", mask, buf);
  return std::string(buf.begin(), buf.end());
}

}  // namespace scape::server
