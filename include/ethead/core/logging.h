// Logging for the whole project goes through spdlog's default logger, which
// writes to stderr. The level comes from --log-level or ETHEAD_LOG_LEVEL
// (trace, debug, info, warn, error, off); tools call InitLogging once.
#ifndef ETHEAD_CORE_LOGGING_H_
#define ETHEAD_CORE_LOGGING_H_

#include <spdlog/spdlog.h>

#include <string>

namespace ethead {

// Parses a level name; throws ethead::Error naming the bad value.
spdlog::level::level_enum ParseLogLevel(const std::string& name);

// Installs the stderr logger. `level` wins when non-empty, then the
// ETHEAD_LOG_LEVEL environment variable, then "info".
void InitLogging(const std::string& level = "");

}  // namespace ethead

#endif  // ETHEAD_CORE_LOGGING_H_
