// Fuzz target: the text rig formats — a projection-matrix file (ReadProjectionCameras,
// ReadProjectionRig) when the first byte is even, Pose2Sim's Calib.toml (ReadPose2SimRig) when it
// is odd; the rest of the input is the file.
#include <cstdint>

#include "core/camera/rig_io.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  if (data[0] % 2 == 0) {
    const std::string path = scape::fuzz::WriteScratch("calib.txt", text);
    (void)scape::ReadProjectionCameras(path);
    (void)scape::ReadProjectionRig(path, scape::ProjectionRigOptions());
  } else {
    (void)scape::ReadPose2SimRig(scape::fuzz::WriteScratch("Calib.toml", text));
  }
  return 0;
}
