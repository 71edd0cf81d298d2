#include "tools/command.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <string>

namespace scape::tools {

int Fail(const absl::Status& status, std::initializer_list<absl::StatusCode> bad_input) {
  std::fprintf(stderr, "scape: error: %s\n", std::string(status.message()).c_str());
  return std::find(bad_input.begin(), bad_input.end(), status.code()) != bad_input.end() ? 2 : 1;
}

absl::Status WriteJsonFile(const std::string& path, const nlohmann::json& j) {
  std::ofstream f(path);
  f << j.dump(2) << "\n";
  if (!f) return absl::InternalError(path + ": cannot write");
  return absl::OkStatus();
}

}  // namespace scape::tools
