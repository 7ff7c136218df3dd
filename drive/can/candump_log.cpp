#include "drive/can/candump_log.hpp"

#include <cctype>
#include <charconv>
#include <cstdio>
#include <stdexcept>

namespace drive {

namespace {

constexpr char kHex[] = "0123456789ABCDEF";

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

[[noreturn]] void bad(std::string_view line, const std::string& why) {
  throw std::invalid_argument("candump line '" + std::string(line) + "': " + why);
}

}  // namespace

std::string format_candump_line(const CandumpRecord& record) {
  const std::int64_t us = record.t.ns() >= 0 ? record.t.ns() / 1000 : -((-record.t.ns() + 999) / 1000);
  const std::int64_t sec = us >= 0 ? us / 1'000'000 : -((-us + 999'999) / 1'000'000);
  const std::int64_t frac = us - sec * 1'000'000;
  char stamp[48];
  std::snprintf(stamp, sizeof stamp, "(%010lld.%06lld) ", static_cast<long long>(sec), static_cast<long long>(frac));
  std::string out = stamp;
  out += record.interface;
  out += ' ';
  const can_frame& f = record.frame;
  char id[16];
  if (f.can_id & CAN_ERR_FLAG) {
    std::snprintf(id, sizeof id, "%08X", static_cast<unsigned>(f.can_id & (CAN_ERR_MASK | CAN_ERR_FLAG)));
  } else if (f.can_id & CAN_EFF_FLAG) {
    std::snprintf(id, sizeof id, "%08X", static_cast<unsigned>(f.can_id & CAN_EFF_MASK));
  } else {
    std::snprintf(id, sizeof id, "%03X", static_cast<unsigned>(f.can_id & CAN_SFF_MASK));
  }
  out += id;
  out += '#';
  const int dlc = f.can_dlc > CAN_MAX_DLEN ? CAN_MAX_DLEN : f.can_dlc;
  if (f.can_id & CAN_RTR_FLAG) {
    out += 'R';
    if (dlc > 0) out += kHex[dlc];
  } else {
    for (int i = 0; i < dlc; ++i) {
      out += kHex[f.data[i] >> 4];
      out += kHex[f.data[i] & 0x0F];
    }
  }
  return out;
}

CandumpRecord parse_candump_line(std::string_view line) {
  std::string_view s = line;
  while (!s.empty() && (s.back() == '\r' || s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  CandumpRecord r;
  // "(seconds.micro)"
  if (s.empty() || s.front() != '(') bad(line, "expected '(' and a timestamp");
  const auto close = s.find(')');
  if (close == std::string_view::npos) bad(line, "timestamp without ')'");
  try {
    r.t = api::Time::parse_seconds(s.substr(1, close - 1));
  } catch (const std::invalid_argument&) {
    bad(line, "timestamp '" + std::string(s.substr(1, close - 1)) + "' is not decimal seconds");
  }
  s.remove_prefix(close + 1);
  if (s.empty() || s.front() != ' ') bad(line, "expected a space after the timestamp");
  while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
  const auto space = s.find(' ');
  if (space == std::string_view::npos || space == 0) bad(line, "expected 'interface id#data'");
  r.interface = std::string(s.substr(0, space));
  s.remove_prefix(space);
  while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
  if (s.find(' ') != std::string_view::npos) bad(line, "unexpected text after the frame");
  const auto hash = s.find('#');
  if (hash == std::string_view::npos) bad(line, "frame without '#'");
  const std::string_view id = s.substr(0, hash);
  std::string_view data = s.substr(hash + 1);
  if (!data.empty() && data.front() == '#') bad(line, "CAN FD frames ('##') are not supported");
  if (id.size() != 3 && id.size() != 8) bad(line, "id '" + std::string(id) + "' is not 3 or 8 hex digits");
  std::uint32_t value = 0;
  for (char c : id) {
    const int v = hex_value(c);
    if (v < 0) bad(line, "id '" + std::string(id) + "' is not hex");
    value = (value << 4) | static_cast<std::uint32_t>(v);
  }
  if (id.size() == 3) {
    if (value > CAN_SFF_MASK) bad(line, "standard id " + std::string(id) + " above 7FF");
    r.frame.can_id = value;
  } else if (value & CAN_ERR_FLAG) {
    r.frame.can_id = value & (CAN_ERR_MASK | CAN_ERR_FLAG);
  } else {
    r.frame.can_id = (value & CAN_EFF_MASK) | CAN_EFF_FLAG;
  }
  if (!data.empty() && (data.front() == 'R' || data.front() == 'r')) {
    r.frame.can_id |= CAN_RTR_FLAG;
    data.remove_prefix(1);
    if (data.size() > 1 || (data.size() == 1 && (data[0] < '0' || data[0] > '8'))) {
      bad(line, "remote request length '" + std::string(data) + "' is not 0..8");
    }
    r.frame.can_dlc = data.empty() ? 0 : static_cast<std::uint8_t>(data[0] - '0');
    return r;
  }
  int n = 0;
  for (std::size_t i = 0; i < data.size();) {
    if (data[i] == '.') {  // can-utils allows dots between bytes
      ++i;
      continue;
    }
    if (i + 1 >= data.size()) bad(line, "odd number of data digits");
    const int hi = hex_value(data[i]), lo = hex_value(data[i + 1]);
    if (hi < 0 || lo < 0) bad(line, "data '" + std::string(data) + "' is not hex");
    if (n == CAN_MAX_DLEN) bad(line, "more than 8 data bytes");
    r.frame.data[n++] = static_cast<std::uint8_t>((hi << 4) | lo);
    i += 2;
  }
  r.frame.can_dlc = static_cast<std::uint8_t>(n);
  return r;
}

std::vector<CandumpRecord> read_candump(std::istream& in, const std::string& source) {
  std::vector<CandumpRecord> out;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      out.push_back(parse_candump_line(line));
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(source + ":" + std::to_string(number) + ": " + e.what());
    }
  }
  return out;
}

std::vector<CandumpRecord> read_candump_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open candump log '" + path + "'");
  return read_candump(in, path);
}

CandumpLog::CandumpLog(const std::string& path) : file_(path, std::ios::out | std::ios::trunc), out_(&file_) {
  if (!file_) throw std::runtime_error("cannot create candump log '" + path + "'");
}

CandumpLog::CandumpLog(std::ostream& out) : out_(&out) {}

void CandumpLog::write(const CandumpRecord& record) {
  const std::string line = format_candump_line(record);
  std::lock_guard<std::mutex> lock(mutex_);
  *out_ << line << '\n';
  out_->flush();
  ++lines_;
}

void CandumpLog::write(api::Time t, std::string_view interface, const can_frame& frame) {
  write(CandumpRecord{t, std::string(interface), frame});
}

std::uint64_t CandumpLog::lines() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return lines_;
}

// ---- LoggingBus --------------------------------------------------------------------------------

LoggingBus::LoggingBus(std::unique_ptr<CanBus> inner, std::shared_ptr<CandumpLog> log, LoggingBusOptions options)
    : inner_(std::move(inner)), log_(std::move(log)), options_(std::move(options)) {
  if (!inner_ || !log_) throw std::invalid_argument("LoggingBus needs a bus and a log");
  if (options_.interface.empty()) {
    options_.interface = inner_->name();
    for (char& c : options_.interface) {
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '.' && c != '-') c = '_';
    }
  }
}

LoggingBus::~LoggingBus() { inner_->stop(); }

void LoggingBus::set_handlers(FrameHandler on_frame, EventHandler on_event) {
  inner_->set_handlers(
      [this, on_frame = std::move(on_frame)](const can_frame& frame, api::Time t) {
        if (options_.log_rx) {
          std::lock_guard<std::mutex> lock(order_);
          log_->write(t, options_.interface, frame);
        }
        if (on_frame) on_frame(frame, t);
      },
      std::move(on_event));
}

std::error_code LoggingBus::start() { return inner_->start(); }

void LoggingBus::stop() { inner_->stop(); }

std::error_code LoggingBus::send(const can_frame& frame) {
  if (!options_.log_tx) return inner_->send(frame);
  std::lock_guard<std::mutex> lock(order_);
  const api::Time t = options_.clock();
  const std::error_code ec = inner_->send(frame);
  if (!ec) log_->write(t, options_.interface, frame);
  return ec;
}

CanBusStats LoggingBus::stats() const { return inner_->stats(); }

std::string LoggingBus::name() const { return inner_->name(); }

std::string LoggingBus::last_error() const { return inner_->last_error(); }

}  // namespace drive
