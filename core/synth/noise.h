#pragma once

// Silhouette noise for synthetic captures: degradations of a clean rendered mask imitating real
// segmentation (seed: scape-shape-and-pose-from-images §5, whose experiments fit to silhouettes of
// known bodies), and the views dropped per frame.

#include <random>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera/camera.h"

namespace scape {

// Degradations of a clean rendered silhouette, imitating real segmentation. Applied per view in
// the order: dilation, erosion, boundary jitter, missing regions, spurious blobs.
struct SilhouetteNoise {
  int dilate_px = 0;  // dilation by a disk of this radius (loose clothing, hair), pixels, >= 0
  int erode_px = 0;   // erosion by a disk of this radius (under-segmentation), pixels, >= 0
  // Boundary jitter: the mask is warped by a smooth random displacement field (each component
  // uniform in [−1, 1] on a grid of spacing jitter_scale_px, bicubically interpolated, scaled to
  // this amplitude), so the boundary wobbles while the area stays nearly the same. Pixels, >= 0.
  double boundary_jitter_px = 0;
  double jitter_scale_px = 12;  // correlation length of the jitter field, pixels, > 0
  // Spurious blobs: filled disks placed in the background away from the silhouette when there is
  // room (new connected components), radius uniform in [min, max] pixels.
  int spurious_blobs = 0;  // >= 0
  double blob_radius_min_px = 2;
  double blob_radius_max_px = 6;
  // Missing regions: disks erased inside the silhouette, centred where the silhouette is at least
  // the radius thick when there is such a place (holes), radius uniform in [min, max] pixels.
  int missing_regions = 0;  // >= 0
  double missing_radius_min_px = 2;
  double missing_radius_max_px = 5;
  // Views dropped per frame: each camera independently with this probability, in [0, 1), but never
  // all of them; plus the named cameras in every frame.
  double drop_view_probability = 0;
  std::vector<std::string> dropped_views;

  // Checks the fields; the message names the bad one.
  absl::Status Validate() const;
};

// The noisy version of `mask` (CV_8UC1, 255 = foreground, any size); the input is unchanged.
// Deterministic for the generator's state. InvalidArgument for a bad mask or bad options.
absl::StatusOr<cv::Mat> ApplyNoise(const cv::Mat& mask, const SilhouetteNoise& noise,
                                   std::mt19937_64& rng);

// The cameras to drop in one frame: noise.dropped_views (each must name a camera of the rig) plus
// each other camera with noise.drop_view_probability, keeping at least one camera unless the named
// ones are all of them. Names in the rig's order.
absl::StatusOr<std::vector<std::string>> ChooseDroppedViews(const CameraRig& rig,
                                                            const SilhouetteNoise& noise,
                                                            std::mt19937_64& rng);

}  // namespace scape
