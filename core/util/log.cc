#include "core/util/log.h"

#include <memory>
#include <mutex>

namespace scape {

spdlog::logger& CoreLog() {
  static std::mutex mutex;
  static std::shared_ptr<spdlog::logger> logger;
  std::lock_guard<std::mutex> lock(mutex);
  if (logger == nullptr) {
    logger = spdlog::get("scape");
    if (logger == nullptr) {
      const auto& sinks = spdlog::default_logger()->sinks();
      logger = std::make_shared<spdlog::logger>("scape", sinks.begin(), sinks.end());
      spdlog::initialize_logger(logger);
    }
  }
  return *logger;
}

}  // namespace scape
