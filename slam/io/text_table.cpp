#include "slam/io/text_table.hpp"

#include <charconv>
#include <cmath>
#include <utility>

namespace slam::io {
namespace {

bool is_separator(char c) { return c == ' ' || c == '\t' || c == ',' || c == '\r'; }

bool looks_numeric(std::string_view s) {
  if (s.empty()) return false;
  const char c = s.front();
  return (c >= '0' && c <= '9') || c == '-' || c == '+' || c == '.';
}

}  // namespace

TextTable::TextTable(std::filesystem::path path) : path_(std::move(path)), in_(path_) {
  if (!in_ || std::filesystem::is_directory(path_)) {
    throw DatasetError(path_.string() + ": cannot open file");
  }
}

bool TextTable::next() {
  while (std::getline(in_, line_)) {
    ++line_number_;
    fields_.clear();
    // A UTF-8 byte-order mark (files saved on Windows) would make the first row look like a header.
    if (line_number_ == 1 && line_.starts_with("\xEF\xBB\xBF")) line_.erase(0, 3);
    std::string_view rest(line_);
    std::size_t i = 0;
    while (i < rest.size() && is_separator(rest[i])) ++i;
    if (i == rest.size() || rest[i] == '#') continue;
    while (i < rest.size()) {
      std::size_t j = i;
      while (j < rest.size() && !is_separator(rest[j])) ++j;
      fields_.push_back({i, j - i});
      i = j;
      while (i < rest.size() && is_separator(rest[i])) ++i;
    }
    if (!seen_data_) {
      seen_data_ = true;
      if (!looks_numeric(field(0))) continue;  // a CSV header such as "timestamp,x,y"
    }
    return true;
  }
  if (in_.bad())
    throw DatasetError(path_.string() + ": read error after line " + std::to_string(line_number_));
  fields_.clear();
  return false;
}

void TextTable::fail(const std::string& message) const {
  throw DatasetError(path_.string() + ":" + std::to_string(line_number_) + ": " + message);
}

void TextTable::expect_fields(std::size_t min, std::size_t max) const {
  if (fields_.size() < min || fields_.size() > max) {
    const std::string want =
        min == max ? std::to_string(min) : std::to_string(min) + " to " + std::to_string(max);
    fail("expected " + want + " fields, found " + std::to_string(fields_.size()));
  }
}

double TextTable::number(std::size_t i) const {
  if (i >= fields_.size()) fail("missing field " + std::to_string(i + 1));
  const std::string_view s = field(i);
  double value = 0.0;
  const auto* first = s.data();
  const auto* last = s.data() + s.size();
  if (!s.empty() && *first == '+') ++first;
  const auto [ptr, ec] = std::from_chars(first, last, value);
  if (ec != std::errc() || ptr != last || !std::isfinite(value)) {
    fail("field " + std::to_string(i + 1) + " is not a number: '" + std::string(s) + "'");
  }
  return value;
}

api::Time TextTable::seconds(std::size_t i) const {
  if (i >= fields_.size()) fail("missing timestamp");
  try {
    return api::Time::parse_seconds(field(i));
  } catch (const std::invalid_argument&) {
    fail("field " + std::to_string(i + 1) + " is not a timestamp in seconds: '" +
         std::string(field(i)) + "'");
  }
}

api::Time TextTable::nanoseconds(std::size_t i) const {
  if (i >= fields_.size()) fail("missing timestamp");
  const std::string_view s = field(i);
  std::int64_t ns = 0;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), ns);
  if (ec != std::errc() || ptr != s.data() + s.size()) {
    fail("field " + std::to_string(i + 1) + " is not a timestamp in nanoseconds: '" +
         std::string(s) + "'");
  }
  return api::Time::from_ns(ns);
}

StampedTable::StampedTable(std::filesystem::path path, StampUnit unit)
    : table_(std::move(path)), unit_(unit) {
  report_.path = table_.path();
}

bool StampedTable::next() {
  while (table_.next()) {
    const api::Time t = unit_ == StampUnit::kSeconds ? table_.seconds(0) : table_.nanoseconds(0);
    if (has_previous_ && t < stamp_) {
      table_.fail("timestamp " + t.to_string() + " s is earlier than the previous row's " +
                  stamp_.to_string() + " s (stamps must not decrease)");
    }
    if (has_previous_ && t == stamp_) {
      ++report_.repeated_stamps;
      continue;
    }
    stamp_ = t;
    has_previous_ = true;
    ++report_.samples;
    return true;
  }
  return false;
}

}  // namespace slam::io
