// Fuzz target: the JSON lines of fitted frames (FrameFitFromJson: frames.jsonl, which `scape
// evaluate` and the clients read back) and a body (BodyParamsFromJson: --start, --body).
#include <cstdint>
#include <string>

#include "core/capture/fit_json.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  (void)scape::FrameFitFromJson(text);
  (void)scape::BodyParamsFromJson(text);
  return 0;
}
