#include "tests/fuzz/fuzz_input.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

namespace scape::fuzz {

namespace fs = std::filesystem;

std::vector<std::string> SplitParts(const uint8_t* data, size_t size, size_t max_parts) {
  const std::string_view all(reinterpret_cast<const char*>(data), size);
  constexpr std::string_view kSeparator = "\n--8<--\n";
  std::vector<std::string> parts;
  size_t start = 0;
  while (parts.size() + 1 < max_parts) {
    const size_t at = all.find(kSeparator, start);
    if (at == std::string_view::npos) break;
    parts.emplace_back(all.substr(start, at - start));
    start = at + kSeparator.size();
  }
  parts.emplace_back(all.substr(start));
  return parts;
}

const std::string& ScratchDir() {
  static const std::string dir = [] {
    const char* tmp = std::getenv("TMPDIR");
    const fs::path d = fs::path(tmp != nullptr && *tmp != '\0' ? tmp : "/tmp") /
                       ("scape_fuzz_" + std::to_string(getpid()));
    fs::create_directories(d);
    return d.string();
  }();
  return dir;
}

void ClearScratch() {
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(ScratchDir(), ec))
    fs::remove_all(e.path(), ec);
}

std::string WriteScratch(const std::string& name, std::string_view bytes) {
  const fs::path p = fs::path(ScratchDir()) / name;
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary)
      .write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return p.string();
}

}  // namespace scape::fuzz
