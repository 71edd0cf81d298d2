#pragma once

// The logger core writes through: "scape", an spdlog logger registered on first use with the
// default logger's sinks (so the format and destination are the main's) and the global level.
// Only the mains choose sinks, formats and levels (spdlog::set_default_logger, spdlog::set_level),
// before they call into core.

#include "spdlog/spdlog.h"

namespace scape {

spdlog::logger& CoreLog();

}  // namespace scape
