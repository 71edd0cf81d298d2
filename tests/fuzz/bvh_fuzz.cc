// Fuzz target: a BVH motion file (ParseBvh).
#include <cstdint>

#include "core/body/bvh.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)scape::ParseBvh(absl::string_view(reinterpret_cast<const char*>(data), size), "fuzz.bvh");
  return 0;
}
