// Fuzz target: an OpenCV intri.yml / extri.yml pair (ReadOpenCvRig), the two files' contents
// split by a "--8<--" line.
#include <cstdint>

#include <opencv2/core.hpp>

#include "core/camera/rig_io.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::vector<std::string> parts = scape::fuzz::SplitParts(data, size, 2);
  const std::string intri = scape::fuzz::WriteScratch("intri.yml", parts[0]);
  const std::string extri =
      scape::fuzz::WriteScratch("extri.yml", parts.size() > 1 ? parts[1] : "");
  (void)scape::ReadOpenCvRig(intri, extri, cv::Size(64, 48));
  return 0;
}
