#pragma once
/// @file
/// server::daemon::Logger: a tiny levelled logger handed down to whoever logs (no global level,
/// ../shared/style.md). Copies share the sink; thread-safe when the sink is (the default is).

#include <functional>
#include <memory>
#include <string>

namespace server::daemon {

enum class LogLevel : int { kDebug = 0, kInfo = 1, kWarn = 2, kError = 3 };
/// "debug", "info", "warn", "error".
const char* to_string(LogLevel level);

class Logger {
 public:
  /// Receives each line at or above the logger's level.
  using Sink = std::function<void(LogLevel level, const std::string& line)>;

  /// Logs to stderr ("robotd [info] ..."), one write per line, serialized.
  explicit Logger(LogLevel level = LogLevel::kInfo);
  Logger(LogLevel level, Sink sink);

  void log(LogLevel level, const std::string& line) const;
  void debug(const std::string& line) const { log(LogLevel::kDebug, line); }
  void info(const std::string& line) const { log(LogLevel::kInfo, line); }
  void warn(const std::string& line) const { log(LogLevel::kWarn, line); }
  void error(const std::string& line) const { log(LogLevel::kError, line); }
  bool enabled(LogLevel level) const { return static_cast<int>(level) >= static_cast<int>(level_); }
  LogLevel level() const { return level_; }

 private:
  LogLevel level_;
  std::shared_ptr<const Sink> sink_;
};

}  // namespace server::daemon
