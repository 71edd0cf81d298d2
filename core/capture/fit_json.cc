#include "core/capture/fit_json.h"

#include "absl/strings/str_cat.h"
#include "core/util/json.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

using nlohmann::json;

}  // namespace

template <typename Json>
void AddBodyParamsJson(const BodyParams& params, Json* object, bool with_betas) {
  (*object)["body_pose"] = JsonArray<Json>(params.body_pose);
  (*object)["global_orient"] = JsonArray<Json>(params.global_orient);
  (*object)["transl"] = JsonArray<Json>(params.transl);
  if (with_betas) (*object)["betas"] = JsonArray<Json>(params.betas);
}

template <typename Json>
absl::StatusOr<BodyParams> BodyParamsFromJsonObject(const Json& object, const std::string& where,
                                                    BodyJsonFields fields) {
  if (!object.is_object())
    return absl::InvalidArgumentError(where.empty() ? std::string("expected an object")
                                                    : absl::StrCat(where, ": expected an object"));
  const auto required = [&](const char* key) {
    if (fields == BodyJsonFields::kAny) return false;
    return fields == BodyJsonFields::kAll || std::string(key) != "betas";
  };
  // The member's numbers; an empty vector when it is absent and optional.
  const auto read = [&](const char* key,
                        std::initializer_list<int> sizes) -> absl::StatusOr<Eigen::VectorXd> {
    if (!required(key) && !object.contains(key)) return Eigen::VectorXd();
    return VectorMemberFromJson(object, key, where, sizes);
  };
  const bool any = fields == BodyJsonFields::kAny;
  BodyParams p;
  SCAPE_ASSIGN_OR_RETURN(p.betas, read("betas", {}));
  SCAPE_ASSIGN_OR_RETURN(p.body_pose, read("body_pose", {}));
  for (const char* key : {"global_orient", "transl"}) {
    SCAPE_ASSIGN_OR_RETURN(const Eigen::VectorXd v, any ? read(key, {0, 3}) : read(key, {3}));
    if (v.size() == 3) (std::string(key) == "transl" ? p.transl : p.global_orient) = v;
  }
  return p;
}

template void AddBodyParamsJson<json>(const BodyParams&, json*, bool);
template void AddBodyParamsJson<nlohmann::ordered_json>(const BodyParams&, nlohmann::ordered_json*,
                                                        bool);
template absl::StatusOr<BodyParams> BodyParamsFromJsonObject<json>(const json&, const std::string&,
                                                                   BodyJsonFields);
template absl::StatusOr<BodyParams> BodyParamsFromJsonObject<nlohmann::ordered_json>(
    const nlohmann::ordered_json&, const std::string&, BodyJsonFields);

std::string FrameFitToJson(const FrameFitResult& fit) {
  json j;
  j["frame"] = fit.frame;
  j["timestamp_s"] = fit.timestamp_s;
  AddBodyParamsJson(fit.params, &j);
  json joints = json::object();
  for (const auto& [name, p] : fit.joints) joints[name] = JsonArray(p);
  j["joints"] = joints;
  json measurements = json::object();
  for (const auto& [name, v] : fit.measurements) measurements[name] = v;
  j["measurements"] = measurements;
  json views = json::array();
  for (size_t v = 0; v < fit.views.size() && v < fit.per_view.size(); ++v)
    views.push_back({{"camera", fit.views[v]},
                     {"precision", fit.per_view[v].precision},
                     {"recall", fit.per_view[v].recall},
                     {"cost", fit.per_view[v].cost}});
  j["views"] = views;
  j["precision"] = fit.precision;
  j["recall"] = fit.recall;
  j["cost"] = fit.cost;
  j["evaluations"] = fit.evaluations;
  j["seconds"] = fit.seconds;
  j["tracked"] = fit.tracked;
  j["stopped"] = fit.stopped;
  return j.dump();
}

absl::StatusOr<BodyParams> BodyParamsFromJson(const std::string& text) {
  const json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object())
    return absl::InvalidArgumentError("body JSON: not a JSON object");
  absl::StatusOr<BodyParams> body = BodyParamsFromJsonObject(j, "", BodyJsonFields::kAll);
  if (!body.ok()) return Prefixed("body JSON", body.status());
  return body;
}

absl::StatusOr<FrameFitResult> FrameFitFromJson(const std::string& text) {
  constexpr char kWhat[] = "frame fit JSON";
  const json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object())
    return absl::InvalidArgumentError(absl::StrCat(kWhat, ": not a JSON object"));
  FrameFitResult f;
  const auto number = [&](const char* key, double* out) -> absl::Status {
    if (!j.contains(key) || !j[key].is_number())
      return absl::InvalidArgumentError(absl::StrCat(kWhat, ": ", key, ": expected a number"));
    *out = j[key].get<double>();
    return absl::OkStatus();
  };
  double v = 0;
  SCAPE_RETURN_IF_ERROR(number("frame", &v));
  f.frame = static_cast<int>(v);
  SCAPE_RETURN_IF_ERROR(number("timestamp_s", &f.timestamp_s));
  absl::StatusOr<BodyParams> params = BodyParamsFromJsonObject(j, "", BodyJsonFields::kAll);
  if (!params.ok()) return Prefixed(kWhat, params.status());
  f.params = std::move(*params);
  if (j.contains("joints") && j["joints"].is_object()) {
    for (const auto& [name, p] : j["joints"].items()) {
      absl::StatusOr<Eigen::VectorXd> x = VectorFromJson(p, "joints." + name, {3});
      if (!x.ok()) return Prefixed(kWhat, x.status());
      f.joints.emplace_back(name, Eigen::Vector3d(*x));
    }
  }
  if (j.contains("measurements") && j["measurements"].is_object()) {
    for (const auto& [name, m] : j["measurements"].items()) {
      if (!m.is_number())
        return absl::InvalidArgumentError(
            absl::StrCat(kWhat, ": measurements.", name, ": expected a number"));
      f.measurements.emplace_back(name, m.get<double>());
    }
  }
  if (j.contains("views") && j["views"].is_array()) {
    for (size_t i = 0; i < j["views"].size(); ++i) {
      const json& view = j["views"][i];
      if (!view.is_object() || !view.contains("camera") || !view["camera"].is_string() ||
          !view.value("precision", json()).is_number() ||
          !view.value("recall", json()).is_number() || !view.value("cost", json()).is_number())
        return absl::InvalidArgumentError(absl::StrCat(
            kWhat, ": views[", i, "]: expected an object with camera, precision, recall and cost"));
      f.views.push_back(view["camera"].get<std::string>());
      SilhouetteScore s;
      s.precision = view["precision"].get<double>();
      s.recall = view["recall"].get<double>();
      s.cost = view["cost"].get<double>();
      f.per_view.push_back(s);
    }
  }
  SCAPE_RETURN_IF_ERROR(number("precision", &f.precision));
  SCAPE_RETURN_IF_ERROR(number("recall", &f.recall));
  SCAPE_RETURN_IF_ERROR(number("cost", &f.cost));
  SCAPE_RETURN_IF_ERROR(number("evaluations", &v));
  f.evaluations = static_cast<int64_t>(v);
  SCAPE_RETURN_IF_ERROR(number("seconds", &f.seconds));
  f.tracked = j.value("tracked", false);
  f.stopped = j.value("stopped", false);
  return f;
}

}  // namespace scape
