#include "core/silhouette/silhouette.h"

#include <cmath>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"

namespace scape {
namespace {

absl::StatusOr<cv::Mat> ToMask(const cv::Mat& image, const Camera& camera, const std::string& what,
                               int threshold) {
  if (image.empty())
    return absl::InvalidArgumentError(absl::StrCat(what, ": not a readable image"));
  if (image.cols != camera.width || image.rows != camera.height)
    return absl::InvalidArgumentError(absl::StrCat(what, ": ", image.cols, "x", image.rows,
                                                   " pixels, camera '", camera.name, "' is ",
                                                   camera.width, "x", camera.height));
  return ThresholdSilhouette(image, threshold);
}

// The width and height a PNG's header (its IHDR chunk) declares; false when `bytes` does not
// start like a PNG.
bool PngHeaderSize(const std::string& bytes, int64_t* width, int64_t* height) {
  static constexpr char kSignature[] = "\x89PNG\r\n\x1a\n";
  if (bytes.size() < 24 || bytes.compare(0, 8, kSignature, 8) != 0 ||
      bytes.compare(12, 4, "IHDR") != 0)
    return false;
  const auto be32 = [&](size_t at) {
    int64_t v = 0;
    for (size_t i = 0; i < 4; ++i) v = (v << 8) | static_cast<unsigned char>(bytes[at + i]);
    return v;
  };
  *width = be32(16);
  *height = be32(20);
  return true;
}

}  // namespace

cv::Mat ThresholdSilhouette(const cv::Mat& image, int threshold) {
  cv::Mat grey = image;
  if (image.channels() > 1) {
    std::vector<cv::Mat> ch;
    cv::split(image, ch);
    cv::Mat sum = cv::Mat::zeros(image.size(), CV_32F);
    for (const cv::Mat& c : ch) {
      cv::Mat f;
      c.convertTo(f, CV_32F);
      sum += f;
    }
    grey = sum / static_cast<double>(ch.size());
  }
  if (grey.depth() == CV_16U) grey.convertTo(grey, CV_32F, 255.0 / 65535.0);
  cv::Mat mask;
  cv::threshold(grey, mask, threshold, 255, cv::THRESH_BINARY);
  if (mask.type() != CV_8UC1) mask.convertTo(mask, CV_8UC1);
  return mask;
}

absl::StatusOr<cv::Mat> LoadSilhouette(const std::string& path, const Camera& camera,
                                       int threshold) {
  if (!std::filesystem::exists(path))
    return absl::NotFoundError(absl::StrCat(path, ": no such silhouette file"));
  cv::Mat image;
  try {
    image = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", e.what()));
  }
  if (image.empty())
    return absl::InvalidArgumentError(absl::StrCat(path, ": missing or not a readable image"));
  return ToMask(image, camera, path, threshold);
}

absl::StatusOr<cv::Mat> DecodeSilhouette(const std::string& bytes, const Camera& camera,
                                         const std::string& what, bool require_single_channel,
                                         int threshold) {
  // PNG only, its size checked before decoding: a small file may declare a huge image.
  int64_t width = 0, height = 0;
  if (!PngHeaderSize(bytes, &width, &height))
    return absl::InvalidArgumentError(absl::StrCat(what, ": not a decodable PNG (no PNG header)"));
  if (width != camera.width || height != camera.height)
    return absl::InvalidArgumentError(absl::StrCat(what, ": ", width, "x", height,
                                                   " pixels, camera '", camera.name, "' is ",
                                                   camera.width, "x", camera.height));
  cv::Mat image;
  try {
    const cv::Mat buf(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
    image = cv::imdecode(buf, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": not a decodable image: ", e.what()));
  }
  if (image.empty()) return absl::InvalidArgumentError(absl::StrCat(what, ": not a decodable PNG"));
  if (require_single_channel && (image.channels() != 1 || image.depth() != CV_8U))
    return absl::InvalidArgumentError(absl::StrCat(
        what, ": expected an 8-bit single-channel PNG, got ", image.channels(), " channels"));
  return ToMask(image, camera, what, threshold);
}

absl::Status BackgroundSubtractionOptions::Validate() const {
  if (!(threshold > 0))
    return absl::InvalidArgumentError("BackgroundSubtractionOptions.threshold must be > 0");
  if (open_radius < 0 || close_radius < 0)
    return absl::InvalidArgumentError("BackgroundSubtractionOptions: radii must be >= 0");
  return absl::OkStatus();
}

absl::StatusOr<cv::Mat> SubtractBackground(const cv::Mat& frame, const cv::Mat& plate,
                                           const BackgroundSubtractionOptions& o) {
  if (auto s = o.Validate(); !s.ok()) return s;
  if (frame.empty() || plate.empty())
    return absl::InvalidArgumentError("background subtraction: empty image");
  if (frame.size() != plate.size() || frame.type() != plate.type())
    return absl::InvalidArgumentError(absl::StrCat("background subtraction: frame ", frame.cols,
                                                   "x", frame.rows, " and plate ", plate.cols, "x",
                                                   plate.rows, " differ in size or type"));
  if (frame.depth() != CV_8U)
    return absl::InvalidArgumentError("background subtraction: 8-bit images only");
  cv::Mat diff, f1, f2;
  frame.convertTo(f1, CV_32F);
  plate.convertTo(f2, CV_32F);
  cv::absdiff(f1, f2, diff);
  diff = diff.mul(diff);
  if (diff.channels() > 1) {
    std::vector<cv::Mat> ch;
    cv::split(diff, ch);
    cv::Mat sum = ch[0].clone();
    for (size_t c = 1; c < ch.size(); ++c) sum += ch[c];
    diff = sum;
  }
  cv::sqrt(diff, diff);
  cv::Mat mask;
  cv::threshold(diff, mask, o.threshold, 255, cv::THRESH_BINARY);
  mask.convertTo(mask, CV_8UC1);
  if (o.open_radius > 0)
    cv::morphologyEx(mask, mask, cv::MORPH_OPEN,
                     cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * o.open_radius + 1,
                                                                           2 * o.open_radius + 1)));
  if (o.close_radius > 0)
    cv::morphologyEx(
        mask, mask, cv::MORPH_CLOSE,
        cv::getStructuringElement(cv::MORPH_ELLIPSE,
                                  cv::Size(2 * o.close_radius + 1, 2 * o.close_radius + 1)));
  if (o.keep_largest) {
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8);
    int best = 0, best_area = 0;
    for (int l = 1; l < n; ++l) {
      if (stats.at<int>(l, cv::CC_STAT_AREA) > best_area) {
        best_area = stats.at<int>(l, cv::CC_STAT_AREA);
        best = l;
      }
    }
    if (best > 0) mask = (labels == best);
  }
  return mask;
}

cv::Mat DownsampleSilhouette(const cv::Mat& mask, int level) {
  if (level <= 0) return mask;
  const double f = std::ldexp(1.0, -level);
  const cv::Size size(std::max(1, static_cast<int>(std::lround(mask.cols * f))),
                      std::max(1, static_cast<int>(std::lround(mask.rows * f))));
  cv::Mat small;
  cv::resize(mask, small, size, 0, 0, cv::INTER_AREA);
  cv::threshold(small, small, 127, 255, cv::THRESH_BINARY);
  return small;
}

cv::Mat ChamferDistance(const cv::Mat& mask) {
  cv::Mat dist;
  if (cv::countNonZero(mask) == 0) {
    dist.create(mask.size(), CV_32F);
    dist.setTo(std::hypot(mask.cols, mask.rows));
    return dist;
  }
  cv::Mat background;
  cv::bitwise_not(mask, background);
  cv::distanceTransform(background, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  return dist;
}

ObservedSilhouette ObservedSilhouette::FromMask(cv::Mat mask) {
  ObservedSilhouette o;
  o.mask = std::move(mask);
  o.distance = ChamferDistance(o.mask);
  o.foreground = cv::countNonZero(o.mask);
  o.bounds = o.foreground > 0 ? cv::boundingRect(o.mask) : cv::Rect();
  return o;
}

ObservedOutline ObservedOutline::FromMask(const cv::Mat& mask) {
  ObservedOutline o;
  if (cv::countNonZero(mask) == 0) {
    o.sdf.create(mask.size(), CV_32F);
    o.sdf.setTo(std::hypot(mask.cols, mask.rows));
    return o;
  }
  // Distance from each background pixel to the foreground and from each foreground pixel to the
  // background; the outline lies half a pixel inside either.
  const cv::Mat outside = ChamferDistance(mask);
  cv::Mat inside;
  cv::distanceTransform(mask, inside, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  o.sdf.create(mask.size(), CV_32F);
  for (int r = 0; r < mask.rows; ++r) {
    const uint8_t* m = mask.ptr<uint8_t>(r);
    const float* out = outside.ptr<float>(r);
    const float* in = inside.ptr<float>(r);
    float* s = o.sdf.ptr<float>(r);
    for (int c = 0; c < mask.cols; ++c) s[c] = m[c] ? 0.5f - in[c] : out[c] - 0.5f;
  }
  // Midpoints of foreground–background pairs, to the right and below each pixel.
  auto add = [&](float u, float v, float nu, float nv) {
    Eigen::Vector2f g;
    SampleSdf(o.sdf, u, v, &g);
    const float n = g.norm();
    o.points.emplace_back(u, v);
    o.normals.push_back(n > 1e-3f ? Eigen::Vector2f(g / n) : Eigen::Vector2f(nu, nv));
  };
  for (int r = 0; r < mask.rows; ++r) {
    const uint8_t* m = mask.ptr<uint8_t>(r);
    const uint8_t* below = r + 1 < mask.rows ? mask.ptr<uint8_t>(r + 1) : nullptr;
    for (int c = 0; c < mask.cols; ++c) {
      const bool fg = m[c] != 0;
      if (c + 1 < mask.cols && fg != (m[c + 1] != 0))
        add(c + 0.5f, static_cast<float>(r), fg ? 1.f : -1.f, 0.f);
      if (below != nullptr && fg != (below[c] != 0))
        add(static_cast<float>(c), r + 0.5f, 0.f, fg ? 1.f : -1.f);
    }
  }
  return o;
}

float SampleSdf(const cv::Mat& sdf, float u, float v, Eigen::Vector2f* gradient) {
  const float uc = std::clamp(u, 0.f, static_cast<float>(sdf.cols - 1));
  const float vc = std::clamp(v, 0.f, static_cast<float>(sdf.rows - 1));
  const int c0 = std::min(static_cast<int>(uc), std::max(sdf.cols - 2, 0));
  const int r0 = std::min(static_cast<int>(vc), std::max(sdf.rows - 2, 0));
  const int c1 = std::min(c0 + 1, sdf.cols - 1), r1 = std::min(r0 + 1, sdf.rows - 1);
  const float fu = uc - c0, fv = vc - r0;
  const float s00 = sdf.at<float>(r0, c0), s01 = sdf.at<float>(r0, c1);
  const float s10 = sdf.at<float>(r1, c0), s11 = sdf.at<float>(r1, c1);
  const float top = s00 + fu * (s01 - s00), bottom = s10 + fu * (s11 - s10);
  if (gradient != nullptr) {
    *gradient = Eigen::Vector2f((1 - fv) * (s01 - s00) + fv * (s11 - s10), bottom - top);
  }
  return top + fv * (bottom - top);
}

absl::Status SilhouetteCostOptions::Validate() const {
  if (!(a > 0 && a < 1))
    return absl::InvalidArgumentError("SilhouetteCostOptions.a must be in (0, 1)");
  return absl::OkStatus();
}

cv::Rect ScoringRegion(const cv::Mat& hypothesis, const ObservedSilhouette& observed) {
  cv::Rect r = cv::boundingRect(hypothesis);
  if (r.area() == 0) r = observed.bounds;
  if (observed.bounds.area() > 0) r |= observed.bounds;
  if (r.area() == 0) return cv::Rect(0, 0, hypothesis.cols, hypothesis.rows);
  r.x -= 1;
  r.y -= 1;
  r.width += 2;
  r.height += 2;
  return r & cv::Rect(0, 0, hypothesis.cols, hypothesis.rows);
}

void HypothesisDistance(const cv::Mat& hypothesis, const cv::Rect& region, cv::Mat* distance) {
  const cv::Mat h = hypothesis(region);
  if (cv::countNonZero(h) == 0) {
    distance->create(h.size(), CV_32F);
    distance->setTo(std::hypot(hypothesis.cols, hypothesis.rows));
    return;
  }
  thread_local cv::Mat background;
  cv::bitwise_not(h, background);
  cv::distanceTransform(background, *distance, cv::DIST_L2, cv::DIST_MASK_3, CV_32F);
}

double MeanOf(const std::vector<SilhouetteScore>& views, double SilhouetteScore::*field) {
  if (views.empty()) return 0;
  double sum = 0;
  for (const SilhouetteScore& v : views) sum += v.*field;
  return sum / views.size();
}

SilhouetteScore ScoreWithDistance(const cv::Mat& hypothesis, const cv::Rect& region,
                                  const cv::Mat& hypothesis_distance,
                                  const ObservedSilhouette& observed,
                                  const SilhouetteCostOptions& options) {
  double sum_h = 0, sum_i = 0;
  int overlap = 0, hyp_count = 0;
  for (int r = 0; r < region.height; ++r) {
    const uint8_t* fh = hypothesis.ptr<uint8_t>(region.y + r) + region.x;
    const uint8_t* fi = observed.mask.ptr<uint8_t>(region.y + r) + region.x;
    const float* ci = observed.distance.ptr<float>(region.y + r) + region.x;
    const float* ch = hypothesis_distance.ptr<float>(r);
    for (int c = 0; c < region.width; ++c) {
      const bool h = fh[c] != 0, i = fi[c] != 0;
      sum_h += h ? ci[c] : 0.0f;
      sum_i += i ? ch[c] : 0.0f;
      overlap += h & i;
      hyp_count += h;
    }
  }
  SilhouetteScore s;
  const double pixels = static_cast<double>(hypothesis.rows) * hypothesis.cols;
  s.cost = (options.a * sum_h + (1 - options.a) * sum_i) / pixels;
  s.precision = hyp_count > 0 ? static_cast<double>(overlap) / hyp_count : 0.0;
  s.recall = observed.foreground > 0 ? static_cast<double>(overlap) / observed.foreground : 0.0;
  return s;
}

SilhouetteScore ScoreSilhouette(const cv::Mat& hypothesis, const ObservedSilhouette& observed,
                                const SilhouetteCostOptions& options, cv::Mat* scratch) {
  const cv::Rect region = ScoringRegion(hypothesis, observed);
  HypothesisDistance(hypothesis, region, scratch);
  return ScoreWithDistance(hypothesis, region, *scratch, observed, options);
}

double ScoreViews(const std::vector<cv::Mat>& hypotheses,
                  const std::vector<ObservedSilhouette>& observed,
                  const SilhouetteCostOptions& options, std::vector<cv::Mat>* scratch,
                  std::vector<SilhouetteScore>* per_view) {
  scratch->resize(hypotheses.size());
  if (per_view != nullptr) per_view->resize(hypotheses.size());
  double total = 0;
  for (size_t v = 0; v < hypotheses.size(); ++v) {
    const SilhouetteScore s = ScoreSilhouette(hypotheses[v], observed[v], options, &(*scratch)[v]);
    total += s.cost;
    if (per_view != nullptr) (*per_view)[v] = s;
  }
  return hypotheses.empty() ? 0.0 : total / hypotheses.size();
}

cv::Mat SilhouetteOverlay(const cv::Mat& hypothesis, const cv::Mat& observed,
                          const cv::Mat& frame) {
  cv::Mat out;
  if (!frame.empty() && frame.size() == observed.size()) {
    if (frame.channels() == 1) {
      cv::cvtColor(frame, out, cv::COLOR_GRAY2BGR);
    } else {
      out = frame.clone();
    }
    out *= 0.35;
  } else {
    out = cv::Mat::zeros(observed.size(), CV_8UC3);
  }
  for (int r = 0; r < out.rows; ++r) {
    const uint8_t* h = hypothesis.ptr<uint8_t>(r);
    const uint8_t* i = observed.ptr<uint8_t>(r);
    cv::Vec3b* o = out.ptr<cv::Vec3b>(r);
    for (int c = 0; c < out.cols; ++c) {
      if (h[c] && i[c]) {
        o[c] = cv::Vec3b(0, 220, 255);  // yellow: both
      } else if (i[c]) {
        o[c] = cv::Vec3b(0, 0, 230);  // red: image only
      } else if (h[c]) {
        o[c] = cv::Vec3b(230, 60, 0);  // blue: model only
      }
    }
  }
  return out;
}

}  // namespace scape
