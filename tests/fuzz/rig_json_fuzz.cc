// Fuzz target: a rig in the project's JSON form (RigFromJsonString). A rig it accepts must
// survive a round trip through RigToJsonString.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "core/camera/rig_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<scape::CameraRig> rig = scape::RigFromJsonString(text);
  if (!rig.ok()) return 0;
  absl::StatusOr<scape::CameraRig> again = scape::RigFromJsonString(scape::RigToJsonString(*rig));
  if (!again.ok() || again->NumCameras() != rig->NumCameras()) std::abort();
  return 0;
}
