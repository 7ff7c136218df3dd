#pragma once
/// @file
/// Frames in candump's log format (`candump -L`, read by canplayer and log2asc from can-utils),
/// one line per frame:
///
///     (1700000000.123456) can0 181#270603
///
/// seconds with 6 decimals (zero-padded to 10 integer digits, as candump does), the interface name, the id in 3 hex digits (standard) or 8 (extended,
/// and error frames with CAN_ERR_FLAG), '#', the data in uppercase hex; a remote request is `#R`,
/// or `#R<dlc>` when it asks for dlc bytes (as can-utils writes it). Stamps are the api::Time
/// given, on the daemon's clock (not the wall clock candump uses): canplayer only needs their
/// differences. A LoggingBus wraps any CanBus to log both directions.

#include <fstream>
#include <istream>
#include <memory>
#include <mutex>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "drive/can/can_bus.hpp"

namespace drive {

struct CandumpRecord {
  api::Time t;            ///< truncated to whole microseconds when written
  std::string interface;  ///< no spaces
  can_frame frame{};
};

/// One line without the newline.
std::string format_candump_line(const CandumpRecord& record);
/// Parses one line (a trailing '\r' or spaces are ignored). Throws std::invalid_argument saying
/// what is wrong on anything that is not a classic CAN frame line (CAN FD `##` lines included).
CandumpRecord parse_candump_line(std::string_view line);
/// Every record of a stream; blank lines are skipped. Errors name the line: "<source>:3: ...".
std::vector<CandumpRecord> read_candump(std::istream& in, const std::string& source = "candump log");
/// The same for a file; throws std::runtime_error when it cannot be opened.
std::vector<CandumpRecord> read_candump_file(const std::string& path);

/// A log being written. Thread-safe; every line is flushed as written, so a crash keeps the log
/// up to its last frame.
class CandumpLog {
 public:
  /// Creates (truncates) the file; throws std::runtime_error with the path when it cannot.
  explicit CandumpLog(const std::string& path);
  /// Writes to a stream the caller keeps alive.
  explicit CandumpLog(std::ostream& out);
  CandumpLog(const CandumpLog&) = delete;
  CandumpLog& operator=(const CandumpLog&) = delete;

  void write(const CandumpRecord& record);
  void write(api::Time t, std::string_view interface, const can_frame& frame);
  std::uint64_t lines() const;

 private:
  mutable std::mutex mutex_;
  std::ofstream file_;
  std::ostream* out_;
  std::uint64_t lines_ = 0;
};

struct LoggingBusOptions {
  /// Interface name written in the log; empty (default): the wrapped bus's name() with any
  /// character other than [A-Za-z0-9_.-] replaced by '_' ("virtual:a" -> "virtual_a").
  std::string interface;
  bool log_rx = true;  ///< log received frames, stamped with the wrapped bus's receive time
  bool log_tx = true;  ///< log frames sent successfully, stamped with `clock` at send()
  Clock clock = steady_now;
};

/// A CanBus that forwards to another and logs every frame through it, in both directions, in the
/// order they happened: a received answer is never logged before the request it answers.
class LoggingBus final : public CanBus {
 public:
  LoggingBus(std::unique_ptr<CanBus> inner, std::shared_ptr<CandumpLog> log, LoggingBusOptions options = {});
  ~LoggingBus() override;

  void set_handlers(FrameHandler on_frame, EventHandler on_event) override;
  std::error_code start() override;
  void stop() override;
  std::error_code send(const can_frame& frame) override;
  CanBusStats stats() const override;
  std::string name() const override;
  std::string last_error() const override;

  CanBus& inner() { return *inner_; }

 private:
  std::unique_ptr<CanBus> inner_;
  std::shared_ptr<CandumpLog> log_;
  LoggingBusOptions options_;
  std::mutex order_;  // held around a send and its log line, and around each received line
};

}  // namespace drive
