#pragma once

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <gtest/gtest.h>

namespace scape::testing {

// A fresh directory under the test temp dir, removed at destruction.
class TempDir {
 public:
  TempDir() {
    static std::mt19937_64 rng(std::random_device{}());
    path_ = std::filesystem::temp_directory_path() / ("scape_test_" + std::to_string(rng()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string File(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

// The shared data folder (MakeHuman, the real capture): $SCAPE_SHARED_DIR, else ../shared next to
// the repository. Tests that need it call GTEST_SKIP() with a message when it is absent.
inline std::string SharedDir() {
  if (const char* env = std::getenv("SCAPE_SHARED_DIR"); env != nullptr && *env != 0) return env;
#ifdef SCAPE_SHARED_DIR
  return SCAPE_SHARED_DIR;
#else
  return "../shared";
#endif
}

inline void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

}  // namespace scape::testing
