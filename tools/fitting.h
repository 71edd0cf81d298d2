#pragma once

// What the fitting subcommands share (`scape fit`, `scape register`, `scape evaluate`, `scape bench
// fit`, `scape capture import`): their search flags, fitting a capture folder into the output
// folder of core/capture/fit_output.h, registering the model to a synthetic capture's truth meshes,
// their exit codes and their printed result.

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/fit_flags.h"
#include "core/body/scape_model.h"
#include "core/capture/accuracy.h"
#include "core/capture/capture.h"
#include "core/fit/mesh_registration.h"
#include "core/fit/sequence_fitter.h"
#include "core/geometry/mesh.h"

namespace scape::tools {

// Fail (tools/command.h) with NotFound and FailedPrecondition also bad input (exit 2).
int FailFitting(const absl::Status& status);

// A fitting command's ending: prints `result` to stdout (JSON indented by 2) and returns 0, or
// FailFitting with its status.
int PrintJsonOrFailFitting(const absl::StatusOr<nlohmann::json>& result);

// The search options every fitting command shares: the fit flags (client/fit_flags.h) and the
// tool's own.
struct SearchArgs : FitFlags {
  double fps = 30;                // frame rate: timestamp_s = frame / fps
  bool cold_every_frame = false;  // no tracking: every frame from the silhouettes alone
  std::string renderer = "cpu";
  std::string start;  // a JSON line (frames.jsonl) the first frame starts from
  // The sequence's posture-invariant shape (core/measure/sequence_shape.h) from this many of its
  // frames (0: none): in the summary and, with an output folder, as posture_invariant_shape.ply;
  // when it cannot be made, the fit is kept and the summary says why
  // (posture_invariant_shape_error).
  int shape_frames = 0;

  // The fit flags (all of them), then --cold, --renderer, --fps, --start and
  // --posture-invariant-shape.
  void Add(CLI::App* c);
};

// A sequence's fitted frames.
struct Fitted {
  std::vector<FrameFitResult> frames;
  std::vector<FrameAccuracy> accuracy;  // when the capture has ground truth
  nlohmann::json summary;               // FitSummaryJson with the caller's keys
};

// Accuracy of one fitted frame (its mesh: `mesh`) against the capture's truth for it (none
// without one); the truth mesh is read from the capture folder.
absl::StatusOr<std::optional<FrameAccuracy>> Compare(const Capture& cap, const FrameFitResult& fit,
                                                     const TriMesh& mesh);

// Fits every frame of a capture, a line of figures per frame on the log. Writes the output folder
// (core/capture/fit_output.h; meshes in `format`, ply or obj) under `out` when it is not empty,
// summary.json with `extra`'s keys when `summary` is set, report.html when `report` is.
absl::StatusOr<Fitted> FitCapture(std::shared_ptr<const ScapeModel> model, const Capture& cap,
                                  const SearchArgs& search, const std::string& out,
                                  const std::string& format, bool overlays, bool summary = false,
                                  const nlohmann::json& extra = nlohmann::json::object(),
                                  bool report = false);

// `scape register`'s options.
struct RegisterArgs {
  std::string model = "out/default.scape", capture, out;
  int betas = SearchArgs().betas;
  int threads = 2;
  int iterations = MeshRegistrationOptions().iterations;
  double cost_a = SearchArgs().cost_a;
  int supersample = SearchArgs().supersample;
};

// Registers the model to each truth mesh of the capture, then scores the registered body against
// the frame's silhouettes with the fitter's cost: beside a fit's frames.jsonl, a lower cost here
// means the search missed the better body, a higher one that the cost prefers the fit's. Writes
// out/frames.jsonl and, when `summary` is set, out/summary.json (with `extra`'s keys). Returns
// the summary: FitSummaryJson with the registration's betas and figures per frame (per_frame).
absl::StatusOr<nlohmann::json> RegisterCapture(
    std::shared_ptr<const ScapeModel> model, const Capture& cap, const RegisterArgs& a,
    const std::string& out, bool summary = false,
    const nlohmann::json& extra = nlohmann::json::object());

}  // namespace scape::tools
