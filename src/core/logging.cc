#include "ethead/core/logging.h"

#include <spdlog/sinks/stdout_color_sinks.h>

#include <cstdlib>

#include "ethead/core/error.h"

namespace ethead {

spdlog::level::level_enum ParseLogLevel(const std::string& name) {
  static const std::pair<const char*, spdlog::level::level_enum> kLevels[] = {
      {"trace", spdlog::level::trace},  {"debug", spdlog::level::debug},
      {"info", spdlog::level::info},    {"warn", spdlog::level::warn},
      {"warning", spdlog::level::warn}, {"error", spdlog::level::err},
      {"off", spdlog::level::off}};
  for (const auto& [n, l] : kLevels)
    if (name == n) return l;
  ETHEAD_FAIL("unknown log level '", name, "' (expected trace, debug, info, warn, error or off)");
}

void InitLogging(const std::string& level) {
  std::string chosen = level;
  if (chosen.empty()) {
    const char* env = std::getenv("ETHEAD_LOG_LEVEL");
    chosen = env && *env ? env : "info";
  }
  auto lvl = WithContext(level.empty() ? "ETHEAD_LOG_LEVEL" : "--log-level",
                         [&] { return ParseLogLevel(chosen); });
  static bool installed = false;
  if (!installed) {
    auto logger = spdlog::stderr_color_mt("ethead");
    logger->set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");
    spdlog::set_default_logger(logger);
    installed = true;
  }
  spdlog::set_level(lvl);
}

}  // namespace ethead
