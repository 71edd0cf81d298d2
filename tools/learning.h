#pragma once

// Learning a model from a database source, shared by `scape learn` and `scape bench learn`.

#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/learn/scape_learner.h"
#include "tools/database_source.h"

namespace scape::tools {

// Loads or generates the database, learns (progress on stderr), writes the model to `model_path`
// (metadata date: now, UTC); returns the learner's report as JSON with the database's name, its
// load time (database_seconds) and the model's vertex and face counts.
absl::StatusOr<nlohmann::json> RunLearn(const DatabaseSource& source, const LearnOptions& options,
                                        const std::string& model_path);

}  // namespace scape::tools
