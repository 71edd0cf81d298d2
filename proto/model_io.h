#pragma once

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/body/scape_model.h"
#include "scape/v1/model.pb.h"

namespace scape {

// Version of the model file format this build writes and reads. Version 2: pose regressors linear
// in R − I (9 features per pose joint); version 1 (axis-angle twists, 3 per joint) is refused with
// a message to re-learn the model.
inline constexpr uint32_t kModelFormatVersion = 2;

// Converts a model to its file message (the model is assumed valid).
scape::v1::ScapeModelFile ModelToProto(const ScapeModel& model);

// Converts a file message to a model and validates it; the error names the first bad field.
absl::StatusOr<ScapeModel> ModelFromProto(const scape::v1::ScapeModelFile& file);

// Writes the model to `path` (binary protobuf). Validates first.
absl::Status SaveModel(const ScapeModel& model, const std::string& path);

// Reads and validates a model file. A missing, truncated, corrupt or foreign file is an error that
// names the path and the problem.
absl::StatusOr<ScapeModel> LoadModel(const std::string& path);

}  // namespace scape
