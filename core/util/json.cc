#include "core/util/json.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace scape {
namespace {

// object[key], or "<path>: missing".
template <typename Json>
absl::StatusOr<const Json*> Member(const Json& object, const std::string& key,
                                   const std::string& path) {
  if (!object.is_object()) return absl::InvalidArgumentError(absl::StrCat(path, ": missing"));
  const auto it = object.find(key);
  if (it == object.end()) return absl::InvalidArgumentError(absl::StrCat(path, ": missing"));
  return &*it;
}

}  // namespace

std::string JsonMemberPath(const std::string& where, const std::string& key) {
  return where.empty() ? key : absl::StrCat(where, ".", key);
}

template <typename Json>
absl::StatusOr<Eigen::VectorXd> VectorFromJson(const Json& value, const std::string& path,
                                               std::initializer_list<int> sizes) {
  if (!value.is_array())
    return absl::InvalidArgumentError(absl::StrCat(path, ": expected an array of numbers"));
  Eigen::VectorXd out(static_cast<Eigen::Index>(value.size()));
  for (size_t i = 0; i < value.size(); ++i) {
    const Json& v = value[i];
    if (!v.is_number()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, "[", i, "]: expected a number (got ", v.dump(), ")"));
    }
    out[static_cast<Eigen::Index>(i)] = v.template get<double>();
  }
  const int n = static_cast<int>(out.size());
  if (sizes.size() > 0 && std::find(sizes.begin(), sizes.end(), n) == sizes.end()) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": expected ", absl::StrJoin(sizes, " or "), " numbers (got ", n, ")"));
  }
  return out;
}

template <typename Json>
absl::StatusOr<Eigen::VectorXd> VectorMemberFromJson(const Json& object, const std::string& key,
                                                     const std::string& where,
                                                     std::initializer_list<int> sizes) {
  const std::string path = JsonMemberPath(where, key);
  absl::StatusOr<const Json*> member = Member(object, key, path);
  if (!member.ok()) return member.status();
  return VectorFromJson(**member, path, sizes);
}

template <typename Json>
absl::StatusOr<Eigen::MatrixXd> MatrixFromJson(const Json& value, const std::string& path, int rows,
                                               int cols) {
  absl::StatusOr<Eigen::VectorXd> v = VectorFromJson(value, path, {rows * cols});
  if (!v.ok()) return v.status();
  Eigen::MatrixXd out(rows, cols);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) out(r, c) = (*v)[r * cols + c];
  return out;
}

template <typename Json>
absl::StatusOr<Eigen::MatrixXd> MatrixMemberFromJson(const Json& object, const std::string& key,
                                                     const std::string& where, int rows, int cols) {
  const std::string path = JsonMemberPath(where, key);
  absl::StatusOr<const Json*> member = Member(object, key, path);
  if (!member.ok()) return member.status();
  return MatrixFromJson(**member, path, rows, cols);
}

#define SCAPE_JSON_INSTANTIATE(Json)                                                             \
  template absl::StatusOr<Eigen::VectorXd> VectorFromJson<Json>(const Json&, const std::string&, \
                                                                std::initializer_list<int>);     \
  template absl::StatusOr<Eigen::VectorXd> VectorMemberFromJson<Json>(                           \
      const Json&, const std::string&, const std::string&, std::initializer_list<int>);          \
  template absl::StatusOr<Eigen::MatrixXd> MatrixFromJson<Json>(const Json&, const std::string&, \
                                                                int, int);                       \
  template absl::StatusOr<Eigen::MatrixXd> MatrixMemberFromJson<Json>(                           \
      const Json&, const std::string&, const std::string&, int, int);
SCAPE_JSON_INSTANTIATE(nlohmann::json)
SCAPE_JSON_INSTANTIATE(nlohmann::ordered_json)
#undef SCAPE_JSON_INSTANTIATE

}  // namespace scape
