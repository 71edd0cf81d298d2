#pragma once

// Learning a model from a database source, shared by `scape learn` and `scape bench learn`.

#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/learn/scape_learner.h"
#include "core/measure/shape_controls.h"
#include "tools/database_source.h"

namespace scape::tools {

// Loads or generates the database, learns (progress on stderr), learns the model's shape controls
// when `control_samples` > 0 and its skeleton is human (ShapeControlOptions::samples), writes the
// model to `model_path` (metadata date: now, UTC); returns the learner's report as JSON with the
// database's name, its load time (database_seconds), the model's vertex and face counts and the
// controls (ControlsJson, or null with the reason they were not learned).
absl::StatusOr<nlohmann::json> RunLearn(const DatabaseSource& source, const LearnOptions& options,
                                        const std::string& model_path, int control_samples);

// Learns `model`'s shape controls (core/measure/shape_controls.h) into it; InvalidArgument when
// its skeleton is not human. Returns ControlsJson plus the samples and seconds used.
absl::StatusOr<nlohmann::json> LearnControlsInto(ScapeModel* model,
                                                 const ShapeControlOptions& options);

// The controls as JSON: per name its unit, mean and standard deviation over the bodies learned
// from; null when none.
nlohmann::json ControlsJson(const ScapeModel& model);

}  // namespace scape::tools
