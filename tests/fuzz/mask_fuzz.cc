// Fuzz target: silhouette images — bytes as sent over the wire (DecodeSilhouette, PNG only and any
// image) and as a file on disk (LoadSilhouette), for a 32 × 24 camera.
#include <cstdint>

#include "core/silhouette/silhouette.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  scape::Camera camera;
  camera.name = "cam00";
  camera.width = 32;
  camera.height = 24;
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  (void)scape::DecodeSilhouette(bytes, camera, "views[cam00]", true);
  (void)scape::DecodeSilhouette(bytes, camera, "views[cam00]", false);
  (void)scape::LoadSilhouette(scape::fuzz::WriteScratch("mask.png", bytes), camera);
  return 0;
}
