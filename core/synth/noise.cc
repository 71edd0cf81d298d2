#include "core/synth/noise.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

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

}  // namespace scape
