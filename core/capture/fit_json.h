#pragma once

// The JSON of fit results and bodies: one FrameFitResult per line of a frames.jsonl (what
// `scape fit`, `scape register` and scape-client write and `scape evaluate` reads), and the four
// body fields (betas, body_pose, global_orient, transl) that start bodies, ground truths and
// parameter files share. Errors name the JSON path of the bad field.

#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/body/body_params.h"
#include "core/fit/sequence_fitter.h"

namespace scape {

// Which of a body's four fields a JSON object must have.
enum class BodyJsonFields {
  kAll,          // all four, global_orient and transl of 3 numbers each
  kAllButBetas,  // as kAll, with betas optional (empty when absent)
  // Each optional: an absent (or empty) betas or body_pose stays empty, an absent (or empty)
  // global_orient or transl zero; present ones have 3 numbers.
  kAny,
};

// Adds the body's fields to `object` in the order body_pose, global_orient, transl, betas
// (betas only when `with_betas`). Json: nlohmann::json or nlohmann::ordered_json.
template <typename Json>
void AddBodyParamsJson(const BodyParams& params, Json* object, bool with_betas = true);

// The body of a JSON object at JSON path `where` ("" for the root) whose other members are
// ignored. InvalidArgument naming the member's path ("<where>.transl: expected 3 numbers (got
// 2)") when a field `fields` requires is missing or a present one is malformed.
template <typename Json>
absl::StatusOr<BodyParams> BodyParamsFromJsonObject(const Json& object, const std::string& where,
                                                    BodyJsonFields fields);

// One frame's result as a JSON object on one line (for JSONL), its keys sorted: betas,
// body_pose, cost, evaluations, frame, global_orient, joints {name: [x, y, z]} (world, metres),
// measurements {name: value}, precision, recall, seconds, stopped, timestamp_s, tracked, transl,
// views [{camera, cost, precision, recall}].
std::string FrameFitToJson(const FrameFitResult& fit);
// A FrameFitToJson line back; InvalidArgument "frame fit JSON: <member>: ..." when a member is
// missing or malformed (joints, measurements and views may be absent).
absl::StatusOr<FrameFitResult> FrameFitFromJson(const std::string& json);
// Only the body of such a line: betas, body_pose, global_orient and transl, all four required
// (other members are ignored), e.g. a start body; errors start "body JSON: ".
absl::StatusOr<BodyParams> BodyParamsFromJson(const std::string& json);

}  // namespace scape
