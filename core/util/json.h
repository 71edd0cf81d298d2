#pragma once

// Eigen vectors and matrices as JSON arrays of numbers, and back with errors that name the value's
// JSON path (e.g. "cameras[1].K: expected 9 numbers (got 8)"). Json is nlohmann::json or
// nlohmann::ordered_json; the readers are instantiated for both.

#include <initializer_list>
#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"

namespace scape {

// The coefficients of `values` as one flat JSON array of numbers: a vector's in order, a
// matrix's row by row (rows·cols numbers, row-major).
template <typename Json = nlohmann::json, typename Derived>
Json JsonArray(const Eigen::DenseBase<Derived>& values) {
  Json out = Json::array();
  for (Eigen::Index r = 0; r < values.rows(); ++r)
    for (Eigen::Index c = 0; c < values.cols(); ++c) out.push_back(values(r, c));
  return out;
}

// The numbers of `value`, a JSON array at JSON path `path`. InvalidArgument "<path>: expected an
// array of numbers", "<path>[i]: expected a number (got <value>)" and, when `sizes` is not empty
// and the count is none of them, "<path>: expected 4 or 5 numbers (got 3)".
template <typename Json>
absl::StatusOr<Eigen::VectorXd> VectorFromJson(const Json& value, const std::string& path,
                                               std::initializer_list<int> sizes = {});

// The numbers of member `key` of `object` (a JSON object at path `where`, "" for the root), read
// as VectorFromJson reads them at path "<where>.<key>"; "<where>.<key>: missing" without it.
template <typename Json>
absl::StatusOr<Eigen::VectorXd> VectorMemberFromJson(const Json& object, const std::string& key,
                                                     const std::string& where,
                                                     std::initializer_list<int> sizes = {});

// A rows × cols matrix from `value`, a flat JSON array of rows·cols numbers, row-major (as
// JsonArray writes it), with VectorFromJson's errors.
template <typename Json>
absl::StatusOr<Eigen::MatrixXd> MatrixFromJson(const Json& value, const std::string& path, int rows,
                                               int cols);

// Member `key` of `object` read as MatrixFromJson reads it at path "<where>.<key>";
// "<where>.<key>: missing" without it.
template <typename Json>
absl::StatusOr<Eigen::MatrixXd> MatrixMemberFromJson(const Json& object, const std::string& key,
                                                     const std::string& where, int rows, int cols);

// "<where>.<key>", or "<key>" when `where` is empty: the JSON path of an object's member.
std::string JsonMemberPath(const std::string& where, const std::string& key);

}  // namespace scape
