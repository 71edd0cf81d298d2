#pragma once

// Checks and decodes the frames of requests. Errors are InvalidArgument naming the field by its
// path in the request, e.g. `frames[3].views["cam02"]: PNG is 3-channel, a single-channel mask is
// needed`.

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "scape/v1/fitting_service.pb.h"

namespace scape::server {

// A frame ready for fitting.
struct DecodedFrame {
  int index = 0;
  double timestamp_s = 0;
  std::vector<cv::Mat>
      masks;      // one per camera of the rig, CV_8UC1 255 = foreground; empty = dropped
  int views = 0;  // observed views
};

// Checks one frame against the rig: index in 0..2^31−1, finite timestamp, at least one view, every
// view naming a camera of the rig, PNG bytes (1..max_image_bytes, the PNG signature, an 8-bit
// single-channel image of the camera's size, decodable) and a foreground in at least one view.
absl::StatusOr<DecodedFrame> DecodeFrame(const v1::Frame& frame, const CameraRig& rig,
                                         const std::string& field, int64_t max_image_bytes);

// Checks a label (at most 128 characters, printable).
absl::Status CheckLabel(const std::string& label, const std::string& field);

// Checks an id of a session or job (non-empty, at most 64 characters) before it is looked up.
absl::Status CheckId(const std::string& id, const std::string& field);

// The PNG of a mask (CV_8UC1).
std::string EncodePng(const cv::Mat& mask);

}  // namespace scape::server
