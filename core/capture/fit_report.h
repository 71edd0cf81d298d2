#pragma once

// One self-contained page a person opens to judge a fitted sequence: report.html in the fit's
// output folder (fit_output.h), with no outside files or scripts: the sequence's figures (the
// summary's keys: frames, speed, precision and recall, the accuracy against ground truth and the
// posture-invariant shape when present), per-frame charts of precision, recall, cost and seconds
// (inline SVG), the measurements with their spread over the frames (mean ± standard deviation, and
// range), and a contact sheet of the overlays (overlays/<frame>/<camera>.png, inlined as PNG data)
// with the worst frames (lowest precision + recall) first.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "core/fit/sequence_fitter.h"

namespace scape {

struct FitReportOptions {
  int contact_frames = 24;    // frames on the contact sheet (the worst ones), >= 0
  int thumbnail_width = 240;  // overlay thumbnails' width, pixels, >= 16
};

// Writes <folder>/report.html for `frames` (in sequence order) and the fit's `summary`
// (FitSummaryJson and the caller's keys), through a temporary file renamed when complete. Overlays
// are read from <folder>/overlays/ when present (a frame without them shows its figures only).
absl::Status WriteFitReport(const std::string& folder, const std::vector<FrameFitResult>& frames,
                            const nlohmann::json& summary, const FitReportOptions& options = {});

}  // namespace scape
