#include "server/daemon/logger.hpp"

#include <cstdio>
#include <mutex>

namespace server::daemon {

const char* to_string(LogLevel level) {
  switch (level) {
    case LogLevel::kDebug: return "debug";
    case LogLevel::kInfo: return "info";
    case LogLevel::kWarn: return "warn";
    case LogLevel::kError: return "error";
  }
  return "?";
}

namespace {
Logger::Sink stderr_sink() {
  auto mutex = std::make_shared<std::mutex>();
  return [mutex](LogLevel level, const std::string& line) {
    const std::string text = std::string("robotd [") + to_string(level) + "] " + line + "\n";
    std::lock_guard<std::mutex> lock(*mutex);
    std::fputs(text.c_str(), stderr);
    std::fflush(stderr);
  };
}
}  // namespace

Logger::Logger(LogLevel level) : Logger(level, stderr_sink()) {}

Logger::Logger(LogLevel level, Sink sink)
    : level_(level), sink_(std::make_shared<const Sink>(std::move(sink))) {}

void Logger::log(LogLevel level, const std::string& line) const {
  if (enabled(level) && sink_ && *sink_) (*sink_)(level, line);
}

}  // namespace server::daemon
