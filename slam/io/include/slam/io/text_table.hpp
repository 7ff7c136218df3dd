#pragma once
/// @file
/// Line-oriented reading of the text files real datasets come in: '#' comment lines, blank
/// lines, fields separated by any mix of spaces, tabs and commas, CRLF or LF line ends, an
/// optional header line. Errors name the file and line.

#include <cstddef>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "api/time.hpp"

namespace slam::io {

/// Bad input in a dataset file. what() is "FILE:LINE: message" when the line is known.
class DatasetError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Streams the data rows of one text file, one at a time (never the whole file in memory).
class TextTable {
 public:
  /// Opens `path`; throws DatasetError when it cannot be opened.
  explicit TextTable(std::filesystem::path path);

  /// Advances to the next data row; false at end of file. Comment and blank lines are skipped.
  /// A first non-comment row whose first field is not a number is taken as a CSV header and
  /// skipped too.
  bool next();

  std::size_t size() const { return fields_.size(); }
  std::string_view field(std::size_t i) const { return fields_.at(i); }
  /// Throws DatasetError (with file:line) unless the row has between min and max fields.
  void expect_fields(std::size_t min, std::size_t max) const;
  /// Field i as a finite double; throws DatasetError naming file:line on failure.
  double number(std::size_t i) const;
  /// Field i as seconds, parsed exactly.
  api::Time seconds(std::size_t i) const;
  /// Field i as an integer count of nanoseconds (EuRoC stamps).
  api::Time nanoseconds(std::size_t i) const;

  std::size_t line_number() const { return line_number_; }
  const std::filesystem::path& path() const { return path_; }
  /// Throws DatasetError("FILE:LINE: message") for the current row.
  [[noreturn]] void fail(const std::string& message) const;

 private:
  std::filesystem::path path_;
  std::ifstream in_;
  std::string line_;
  std::vector<std::string_view> fields_;
  std::size_t line_number_ = 0;
  bool seen_data_ = false;
};

}  // namespace slam::io
