// Fuzz target: a capture folder (ReadCapture with its masks): the input's parts are rig.json,
// ground_truth.json, frames/000000/cam00.png and frames/000001/cam01.png, split by "--8<--" lines.
#include <cstdint>

#include "core/capture/capture.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const char* const kNames[] = {"cap/rig.json", "cap/ground_truth.json",
                                       "cap/frames/000000/cam00.png",
                                       "cap/frames/000001/cam01.png"};
  const std::vector<std::string> parts = scape::fuzz::SplitParts(data, size, 4);
  scape::fuzz::ClearScratch();
  for (size_t i = 0; i < parts.size(); ++i) scape::fuzz::WriteScratch(kNames[i], parts[i]);
  (void)scape::ReadCapture(scape::fuzz::ScratchDir() + "/cap", true);
  return 0;
}
