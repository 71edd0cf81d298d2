#pragma once

// Silhouettes and the silhouette likelihood (seed: scape-shape-and-pose-from-images §5, Eq. 5):
//   −log p(I | s) = (1/|I|) Σ_pixels [ a · F_H · C_I + (1 − a) · F_I · C_H ]
// per view, averaged over views, where F_H, F_I are the hypothesis' and the image's foreground
// masks (1 = foreground) and C_H, C_I their Chamfer distance maps (distance in pixels to the
// nearest foreground pixel, 0 inside). a > 0.5 weighs the hypothesis spilling out of the image
// silhouette more heavily, because image silhouettes are usually wider (clothing).
//
// Masks are CV_8UC1, 255 = foreground, 0 = background, of the camera's calibrated size.

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera/camera.h"

namespace scape {

// The foreground of a picture of any channel count and of 8 or 16 bits: its grey level (the mean of
// the channels, 16-bit scaled to 0..255) above `threshold`; CV_8UC1, 255 = foreground.
cv::Mat ThresholdSilhouette(const cv::Mat& image, int threshold = 127);

// Reads a silhouette PNG (any channel count or depth; grey = the mean of the channels) and
// thresholds it (> threshold is foreground). Errors name the file: unreadable, or a size other than
// the camera's.
absl::StatusOr<cv::Mat> LoadSilhouette(const std::string& path, const Camera& camera,
                                       int threshold = 127);

// Decodes a PNG held in memory (as sent over the wire) the same way; `what` names it in errors.
// Only single-channel 8-bit images are accepted when `require_single_channel` is set. Other
// formats, and a PNG whose header declares another size than the camera's, are refused before
// anything is decoded.
absl::StatusOr<cv::Mat> DecodeSilhouette(const std::string& bytes, const Camera& camera,
                                         const std::string& what, bool require_single_channel,
                                         int threshold = 127);

struct BackgroundSubtractionOptions {
  double threshold = 30.0;   // colour distance (0..441 for 8-bit BGR) above which a pixel differs
  int open_radius = 1;       // morphological opening (noise), pixels, >= 0
  int close_radius = 3;      // morphological closing (holes), pixels, >= 0
  bool keep_largest = true;  // keep only the largest connected foreground region
  absl::Status Validate() const;
};

// Foreground of a raw frame against a background plate of the same size and type (8-bit, 1 or 3
// channels): per-pixel colour distance, thresholded, cleaned by opening and closing.
absl::StatusOr<cv::Mat> SubtractBackground(const cv::Mat& frame, const cv::Mat& plate,
                                           const BackgroundSubtractionOptions& options = {});

// The mask at `level` of the pyramid: level 0 is the mask itself, level l is 2^-l of its size
// (area-averaged, then thresholded at half), matching Camera::Scaled(2^-l).
cv::Mat DownsampleSilhouette(const cv::Mat& mask, int level);

// Chamfer distance map of a mask: CV_32F, distance (pixels) to the nearest foreground pixel, 0
// inside. An empty mask gives the image diagonal everywhere.
cv::Mat ChamferDistance(const cv::Mat& mask);

// One observed view at one resolution: the mask, its Chamfer map and its foreground count.
struct ObservedSilhouette {
  cv::Mat mask;      // CV_8UC1
  cv::Mat distance;  // CV_32F, C_I
  int foreground = 0;
  cv::Rect bounds;  // bounding box of the foreground (empty when there is none)
  static ObservedSilhouette FromMask(cv::Mat mask);
};

// The outline of an observed silhouette, for the contour terms of the local optimization
// (core/fit/contour_fit.h). The outline runs between the centres of a foreground pixel and a
// 4-neighbouring background pixel, where a rendered body's outline falls when its projected
// contour separates the two pixel centres.
struct ObservedOutline {
  // CV_32F, the mask's size: signed distance to the outline, pixels; > 0 outside the foreground,
  // < 0 inside (±0.5 at the pixels next to it). Without a foreground, the image diagonal.
  cv::Mat sdf;
  // The outline's points (pixels): the midpoint of every foreground–background 4-neighbour pair,
  // about one per pixel of outline length; and their normals (unit, out of the foreground).
  std::vector<Eigen::Vector2f> points;
  std::vector<Eigen::Vector2f> normals;
  static ObservedOutline FromMask(const cv::Mat& mask);
};

// The signed distance at (u, v) (pixels; bilinear between pixel centres, clamped to the image),
// with its gradient (per pixel) in `gradient` when non-null.
float SampleSdf(const cv::Mat& sdf, float u, float v, Eigen::Vector2f* gradient = nullptr);

// Per-view agreement of a hypothesis with the image.
struct SilhouetteScore {
  double cost = 0;       // Eq. 5 for this view
  double precision = 0;  // |F_H ∩ F_I| / |F_H| (0 when the hypothesis is empty)
  double recall = 0;     // |F_H ∩ F_I| / |F_I|
};

// The mean of one field (e.g. &SilhouetteScore::precision) over views; 0 for none.
double MeanOf(const std::vector<SilhouetteScore>& views, double SilhouetteScore::*field);

struct SilhouetteCostOptions {
  double a = 0.75;  // weight of the hypothesis-outside-image term, in (0, 1)
  absl::Status Validate() const;
};

// The pixels Eq. 5 can charge: the bounding box of both foregrounds, grown by a pixel. Outside it
// F_H = F_I = 0, and inside it C_H is exact (every hypothesis pixel lies in it), so restricting
// the distance transform and the sums to it changes nothing but the time.
cv::Rect ScoringRegion(const cv::Mat& hypothesis, const ObservedSilhouette& observed);

// C_H of a rendered hypothesis over `region` into `distance` (region-sized; 3×3 chamfer mask for
// per-evaluation speed, the observed side is exact). An empty hypothesis gives the image diagonal.
void HypothesisDistance(const cv::Mat& hypothesis, const cv::Rect& region, cv::Mat* distance);

// Eq. 5 for one view from the hypothesis and its distance map C_H over `region`.
SilhouetteScore ScoreWithDistance(const cv::Mat& hypothesis, const cv::Rect& region,
                                  const cv::Mat& hypothesis_distance,
                                  const ObservedSilhouette& observed,
                                  const SilhouetteCostOptions& options);

// Eq. 5 for one view. `hypothesis` is the rendered mask (same size as the observation).
// `scratch` holds the hypothesis' distance map between calls (no allocation once sized).
SilhouetteScore ScoreSilhouette(const cv::Mat& hypothesis, const ObservedSilhouette& observed,
                                const SilhouetteCostOptions& options, cv::Mat* scratch);

// The mean cost over views, with each view's score in `per_view` when non-null.
double ScoreViews(const std::vector<cv::Mat>& hypotheses,
                  const std::vector<ObservedSilhouette>& observed,
                  const SilhouetteCostOptions& options, std::vector<cv::Mat>* scratch,
                  std::vector<SilhouetteScore>* per_view = nullptr);

// Overlay of a hypothesis on an observation (BGR, as in the seed's Fig. 5): overlap yellow, image
// only red, model only blue, background black; drawn over `frame` (dimmed) when it is non-empty.
cv::Mat SilhouetteOverlay(const cv::Mat& hypothesis, const cv::Mat& observed,
                          const cv::Mat& frame = cv::Mat());

}  // namespace scape
