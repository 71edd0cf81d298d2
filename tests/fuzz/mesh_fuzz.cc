// Fuzz target: mesh files — OBJ (ReadObj) when the first byte is even, PLY (ReadPly, ASCII or
// binary) when it is odd; the rest of the input is the file.
#include <cstdint>

#include "core/geometry/mesh_io.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string_view bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  if (data[0] % 2 == 0)
    (void)scape::ReadObj(scape::fuzz::WriteScratch("mesh.obj", bytes));
  else
    (void)scape::ReadPly(scape::fuzz::WriteScratch("mesh.ply", bytes));
  return 0;
}
