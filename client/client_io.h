#pragma once

// What scape-client reads from and writes to disk: sequences (a rig and frames/<frame:06d>/
// <camera>.png, the capture layout of core/capture/capture.h, sent as the files' bytes, not
// decoded) and results, in the output folder `scape fit` writes (core/capture/fit_output.h:
// frames.jsonl, meshes/, overlays/, motion.bvh, summary.json), so that both tools' outputs are
// interchangeable.

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/body/skeleton.h"
#include "core/camera/camera.h"
#include "core/capture/accuracy.h"
#include "core/capture/capture.h"
#include "core/capture/fit_output.h"
#include "core/geometry/mesh.h"
#include "scape/v1/fitting_service.pb.h"

namespace scape::client {

struct LocalFrame {
  int index = 0;
  std::vector<std::string> paths;  // one per camera of the rig; "" = dropped view
};

struct LocalSequence {
  std::string folder;  // the capture folder ("" when given as rig + frames folder)
  CameraRig rig;
  std::vector<LocalFrame> frames;  // ascending indices
  std::optional<CaptureGroundTruth> ground_truth;
};

// Where a sequence is: a capture folder (rig.json, frames/, optional ground_truth.json), or a rig
// file (rig.json, or intri.yml with extri.yml) with a frames folder.
struct SequenceInput {
  std::string capture;
  std::string rig, intri, extri;
  std::string frames;
  // Only frames first..first+count−1 of the listing (count 0: all).
  int first = 0, count = 0;
  absl::Status Validate() const;
};

absl::StatusOr<LocalSequence> LoadSequence(const SequenceInput& input);

// Frame i of the sequence as a message (the PNG files' bytes), timestamp index / fps.
absl::StatusOr<v1::Frame> ReadFrame(const LocalSequence& sequence, int i, double fps);

// The outputs of a fit (see the file comment).
struct OutputOptions {
  std::string out;  // folder; "" = write nothing
  bool meshes = false, bvh = false, overlays = false;
  bool report = false;  // report.html (fit_report.h); needs overlays for its contact sheet
  double fps = 30;  // BVH frame rate
  // What the requests must ask for to produce these outputs.
  void Request(v1::FitOptions* options, bool evaluate) const;
  bool NeedsTemplate(bool evaluate) const { return meshes || evaluate; }
};

// The outputs of a fit's results: the client's side of core/capture/fit_output.h's writer (the
// results' meshes, overlays of the returned silhouettes over the sequence's masks, accuracy
// against the sequence's ground truth, the BVH on the model's skeleton).
class ResultWriter {
 public:
  // `info` needs the template (include_template) when meshes are written or accuracy is computed;
  // `sequence` (may be null) gives the observed masks for overlays and the ground truth.
  static absl::StatusOr<std::unique_ptr<ResultWriter>> Create(const OutputOptions& options,
                                                              const v1::ModelInfo& info,
                                                              const LocalSequence* sequence,
                                                              bool evaluate);
  // Writes one result (a frame whose fit failed is counted and skipped).
  absl::Status Add(const v1::FrameResult& result);
  // One line about a result (for live progress): precision, recall, cost, time, accuracy.
  std::string Describe(const v1::FrameResult& result) const;
  // The BVH and summary.json (FitOutputWriter::Finish: the summary of `scape fit`, with
  // failed_frames, the daemon's model file as model, and `extra`'s keys); returns the summary.
  absl::StatusOr<nlohmann::json> Finish(const nlohmann::json& extra = nlohmann::json::object());

  int frames() const { return static_cast<int>(output_->frames().size()); }
  int failed() const { return output_->failed(); }

 private:
  ResultWriter() = default;

  OutputOptions options_;
  const LocalSequence* sequence_ = nullptr;
  bool evaluate_ = false;
  std::string model_path_;
  Faces faces_;
  std::optional<Skeleton> skeleton_;
  std::unique_ptr<FitOutputWriter> output_;
  std::map<int, FrameAccuracy> accuracy_by_frame_;
  std::vector<v1::NamedPoint> rest_joints_;
};

// A body from a JSON file: {"betas": [...], "body_pose": [...], "global_orient": [3], "transl":
// [3]} (every key optional), e.g. one line of a frames.jsonl.
absl::StatusOr<v1::BodyParams> ReadBodyJson(const std::string& path);

// Reads a rig file: rig.json, or intri.yml with extri.yml.
absl::StatusOr<CameraRig> ReadRig(const std::string& rig, const std::string& intri,
                                  const std::string& extri);

}  // namespace scape::client
