#pragma once

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "core/body/human_skeleton.h"
#include "core/body/rotation.h"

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

// HumanJoints in an A-pose, as the MakeHuman rig stands: each arm turned `down` radians below
// the horizontal about the forward axis at its shoulder, and the arm joints' DOF frames turned
// with it (so a shoulder's x DOF twists about the lowered bone, not about the body's lateral axis).
inline std::vector<Joint> APoseHumanJoints(double down = 48 * 3.14159265358979323846 / 180) {
  std::vector<Joint> joints = HumanJoints();
  for (const int shoulder : {kLeftUpperArm, kRightUpperArm}) {
    const double sign = shoulder == kLeftUpperArm ? -1.0 : 1.0;
    const Eigen::Matrix3d turn = AxisRotation(1, sign * down);
    const Eigen::Vector3d at = joints[shoulder].rest_position;
    for (int j = shoulder; j < shoulder + 3; ++j) {
      joints[j].rest_position = at + turn * (joints[j].rest_position - at);
      joints[j].frame = turn;
    }
  }
  return joints;
}

inline void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

}  // namespace scape::testing
