#include "core/capture/fit_report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <numeric>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_replace.h"
#include "core/util/file_io.h"

namespace scape {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string Escape(const std::string& s) {
  return absl::StrReplaceAll(s, {{"&", "&amp;"}, {"<", "&lt;"}, {">", "&gt;"}, {"\"", "&quot;"}});
}

std::string Number(double v) {
  if (!std::isfinite(v)) return "–";
  if (std::abs(v) < 1e-12) return "0";
  if (v != 0 && (std::abs(v) >= 1e5 || std::abs(v) < 1e-3)) return absl::StrFormat("%.3g", v);
  return absl::StrFormat("%.4g", v);
}

// A line chart of one per-frame series: `frames` on x, `values` on y, as an inline SVG with its
// axes' ranges written at the corners. `id` names the chart (the browser test finds it).
std::string LineChart(const std::string& id, const std::string& title,
                      const std::vector<int>& frames, const std::vector<double>& values,
                      const std::string& colour) {
  constexpr double kW = 560, kH = 180, kL = 56, kR = 12, kT = 24, kB = 28;
  double lo = *std::min_element(values.begin(), values.end());
  double hi = *std::max_element(values.begin(), values.end());
  if (hi - lo < 1e-12) {
    lo -= 0.5 * std::max(1e-3, std::abs(lo));
    hi += 0.5 * std::max(1e-3, std::abs(hi));
  }
  const double f0 = frames.front(), f1 = std::max<double>(frames.back(), frames.front() + 1);
  const auto x = [&](double f) { return kL + (f - f0) / (f1 - f0) * (kW - kL - kR); };
  const auto y = [&](double v) { return kT + (hi - v) / (hi - lo) * (kH - kT - kB); };
  std::string points;
  for (size_t i = 0; i < values.size(); ++i)
    absl::StrAppend(&points, absl::StrFormat("%.1f,%.1f ", x(frames[i]), y(values[i])));
  std::string svg = absl::StrFormat(
      "<svg class=\"chart\" id=\"%s\" viewBox=\"0 0 %g %g\" width=\"%g\" height=\"%g\" "
      "role=\"img\" aria-label=\"%s\">",
      id, kW, kH, kW, kH, Escape(title));
  absl::StrAppend(&svg, absl::StrFormat("<text x=\"%g\" y=\"16\" class=\"title\">%s</text>", kL,
                                        Escape(title)));
  absl::StrAppend(
      &svg, absl::StrFormat("<rect x=\"%g\" y=\"%g\" width=\"%g\" height=\"%g\" class=\"frame\"/>",
                            kL, kT, kW - kL - kR, kH - kT - kB));
  absl::StrAppend(&svg, absl::StrFormat("<text x=\"%g\" y=\"%g\" class=\"tick\" "
                                        "text-anchor=\"end\">%s</text>",
                                        kL - 4, kT + 8, Number(hi)));
  absl::StrAppend(&svg, absl::StrFormat("<text x=\"%g\" y=\"%g\" class=\"tick\" "
                                        "text-anchor=\"end\">%s</text>",
                                        kL - 4, kH - kB, Number(lo)));
  absl::StrAppend(&svg, absl::StrFormat("<text x=\"%g\" y=\"%g\" class=\"tick\">frame %d</text>",
                                        kL, kH - 8, frames.front()));
  absl::StrAppend(&svg, absl::StrFormat("<text x=\"%g\" y=\"%g\" class=\"tick\" "
                                        "text-anchor=\"end\">frame %d</text>",
                                        kW - kR, kH - 8, frames.back()));
  if (values.size() == 1) {
    absl::StrAppend(&svg, absl::StrFormat("<circle cx=\"%.1f\" cy=\"%.1f\" r=\"3\" fill=\"%s\"/>",
                                          x(frames[0]), y(values[0]), colour));
  } else {
    absl::StrAppend(&svg, absl::StrFormat("<polyline fill=\"none\" stroke=\"%s\" "
                                          "stroke-width=\"1.5\" points=\"%s\"/>",
                                          colour, points));
  }
  absl::StrAppend(&svg, "</svg>");
  return svg;
}

// A PNG file as an <img> of width `width` (downscaled), or "" when it cannot be read.
std::string InlineImage(const fs::path& path, int width, const std::string& alt) {
  const cv::Mat image = cv::imread(path.string(), cv::IMREAD_COLOR);
  if (image.empty()) return "";
  cv::Mat small = image;
  if (image.cols > width) {
    cv::resize(image, small, cv::Size(width, std::max(1, image.rows * width / image.cols)), 0, 0,
               cv::INTER_AREA);
  }
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", small, png)) return "";
  return absl::StrFormat(
      "<img alt=\"%s\" width=\"%d\" height=\"%d\" src=\"data:image/png;base64,%s\">", Escape(alt),
      small.cols, small.rows, absl::Base64Escape(std::string(png.begin(), png.end())));
}

// Rows of a two-column table of a JSON object's scalar leaves ("accuracy.mpjpe_mm": 10.4).
void Flatten(const json& j, const std::string& prefix,
             std::vector<std::pair<std::string, std::string>>* rows) {
  if (j.is_object()) {
    for (const auto& [k, v] : j.items()) Flatten(v, prefix.empty() ? k : prefix + "." + k, rows);
  } else if (j.is_number()) {
    rows->emplace_back(prefix, Number(j.get<double>()));
  } else if (j.is_string() || j.is_boolean()) {
    rows->emplace_back(prefix, j.is_string() ? j.get<std::string>() : j.dump());
  }
}

constexpr char kStyle[] = R"(
body { font: 14px system-ui, sans-serif; margin: 24px; color: #222; }
h1 { font-size: 22px; } h2 { font-size: 17px; margin-top: 28px; }
table { border-collapse: collapse; } td, th { padding: 2px 10px; text-align: left; }
td.n { text-align: right; font-variant-numeric: tabular-nums; }
tr:nth-child(even) { background: #f4f4f4; }
.charts { display: flex; flex-wrap: wrap; gap: 12px; }
svg.chart { background: #fff; border: 1px solid #ddd; }
svg .title { font-size: 13px; font-weight: 600; } svg .tick { font-size: 10px; fill: #555; }
svg .frame { fill: none; stroke: #ccc; }
.sheet .frame { margin: 10px 0; } .sheet img { margin: 2px; border: 1px solid #ccc; }
.legend span { display: inline-block; padding: 0 6px; margin-right: 6px; }
)";

}  // namespace

absl::Status WriteFitReport(const std::string& folder, const std::vector<FrameFitResult>& frames,
                            const json& summary, const FitReportOptions& options) {
  if (options.contact_frames < 0 || options.thumbnail_width < 16)
    return absl::InvalidArgumentError(
        "FitReportOptions: contact_frames must be >= 0 and thumbnail_width >= 16");
  std::string html = absl::StrCat(
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
      "<title>scape fit report</title><style>",
      kStyle, "</style></head><body>\n<h1>Fit of ", frames.size(), " frame",
      frames.size() == 1 ? "" : "s", "</h1>\n");

  // The figures.
  absl::StrAppend(&html, "<h2>Figures</h2>\n<table id=\"figures\">");
  std::vector<std::pair<std::string, std::string>> rows;
  json figures = summary;
  figures.erase("measurements");
  Flatten(figures, "", &rows);
  for (const auto& [k, v] : rows)
    absl::StrAppend(&html, "<tr><td>", Escape(k), "</td><td class=\"n\">", Escape(v), "</td></tr>");
  absl::StrAppend(&html, "</table>\n");

  if (!frames.empty()) {
    // Per-frame charts.
    std::vector<int> numbers;
    std::vector<double> precision, recall, cost, seconds;
    for (const FrameFitResult& f : frames) {
      numbers.push_back(f.frame);
      precision.push_back(f.precision);
      recall.push_back(f.recall);
      cost.push_back(f.cost);
      seconds.push_back(f.seconds);
    }
    absl::StrAppend(&html, "<h2>Per frame</h2>\n<div class=\"charts\">",
                    LineChart("chart-precision", "precision", numbers, precision, "#1f77b4"),
                    LineChart("chart-recall", "recall", numbers, recall, "#2ca02c"),
                    LineChart("chart-cost", "cost (silhouette Chamfer)", numbers, cost, "#d62728"),
                    LineChart("chart-seconds", "seconds", numbers, seconds, "#9467bd"), "</div>\n");

    // Measurements over the frames.
    std::map<std::string, std::vector<double>> by_name;
    std::vector<std::string> order;
    for (const FrameFitResult& f : frames)
      for (const auto& [name, v] : f.measurements) {
        if (!by_name.count(name)) order.push_back(name);
        by_name[name].push_back(v);
      }
    if (!order.empty()) {
      absl::StrAppend(&html,
                      "<h2>Measurements over the frames</h2>\n<table id=\"measurements\">"
                      "<tr><th>measurement</th><th>mean</th><th>± sd</th><th>min</th>"
                      "<th>max</th></tr>");
      for (const std::string& name : order) {
        const std::vector<double>& v = by_name[name];
        const double mean = std::accumulate(v.begin(), v.end(), 0.0) / v.size();
        double var = 0;
        for (const double x : v) var += (x - mean) * (x - mean) / v.size();
        absl::StrAppend(&html, "<tr><td>", Escape(name), "</td><td class=\"n\">", Number(mean),
                        "</td><td class=\"n\">", Number(std::sqrt(var)), "</td><td class=\"n\">",
                        Number(*std::min_element(v.begin(), v.end())), "</td><td class=\"n\">",
                        Number(*std::max_element(v.begin(), v.end())), "</td></tr>");
      }
      absl::StrAppend(&html,
                      "</table>\n<p>Metres (volume m³); the shape of each frame's fit.</p>\n");
    }

    // The contact sheet, worst frames first.
    std::vector<size_t> worst(frames.size());
    std::iota(worst.begin(), worst.end(), 0);
    std::stable_sort(worst.begin(), worst.end(), [&](size_t a, size_t b) {
      return frames[a].precision + frames[a].recall < frames[b].precision + frames[b].recall;
    });
    worst.resize(std::min<size_t>(worst.size(), options.contact_frames));
    absl::StrAppend(&html,
                    "<h2>Overlays, worst frames first</h2>\n<p class=\"legend\">"
                    "<span style=\"background:#ff0\">both</span><span style=\"background:#f66\">"
                    "image only</span><span style=\"background:#69f\">body only</span></p>\n"
                    "<div class=\"sheet\" id=\"contact-sheet\">");
    for (const size_t i : worst) {
      const FrameFitResult& f = frames[i];
      absl::StrAppend(&html, "<div class=\"frame\"><div><b>frame ", f.frame, "</b>: precision ",
                      Number(f.precision), ", recall ", Number(f.recall), ", cost ", Number(f.cost),
                      f.tracked ? ", tracked" : ", cold", "</div>");
      const fs::path dir = fs::path(folder) / "overlays" / absl::StrFormat("%06d", f.frame);
      for (size_t v = 0; v < f.views.size(); ++v) {
        const std::string img = InlineImage(dir / (f.views[v] + ".png"), options.thumbnail_width,
                                            absl::StrCat("frame ", f.frame, ", ", f.views[v]));
        if (!img.empty()) absl::StrAppend(&html, img);
      }
      absl::StrAppend(&html, "</div>\n");
    }
    absl::StrAppend(&html, "</div>\n");
  }
  // The page marks itself loaded: the browser test reads the mark from the rendered DOM.
  absl::StrAppend(&html,
                  "<script>document.body.dataset.loaded = String(document.querySelectorAll("
                  "'svg.chart').length);</script>\n</body></html>\n");

  return WriteFileAtomically((fs::path(folder) / "report.html").string(), html);
}

}  // namespace scape
