#pragma once

// What the fuzz targets share: an input split into several files' contents, and files written to
// a folder of the process's own (the parsers of outside data mostly read paths).

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace scape::fuzz {

// The parts of `data` between separator lines "\n--8<--\n", at most `max_parts` (the last part
// keeps any further separators). An input without a separator is one part.
std::vector<std::string> SplitParts(const uint8_t* data, size_t size, size_t max_parts);

// A folder of this process's own, made on first use and emptied by ClearScratch().
const std::string& ScratchDir();
void ClearScratch();

// Writes `bytes` to ScratchDir()/`name` (folders made as needed); returns the path.
std::string WriteScratch(const std::string& name, std::string_view bytes);

}  // namespace scape::fuzz
