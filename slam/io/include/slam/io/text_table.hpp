#pragma once
/// @file
/// Line-oriented reading of the text files real datasets come in: '#' comment lines, blank
/// lines, fields separated by any mix of spaces, tabs and commas, CRLF or LF line ends, an
/// optional header line. Errors name the file and line.

#include <cstddef>
#include <cstdint>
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
  /// Field i of the current row (valid until the next call to next()); throws std::out_of_range.
  std::string_view field(std::size_t i) const {
    const Span& f = fields_.at(i);
    return std::string_view(line_).substr(f.begin, f.size);
  }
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
  struct Span {
    std::size_t begin;
    std::size_t size;
  };
  std::vector<Span> fields_;  // offsets into line_, so that a moved table stays valid
  std::size_t line_number_ = 0;
  bool seen_data_ = false;
};

/// How a sensor file writes its stamps.
enum class StampUnit : std::uint8_t {
  kSeconds,      ///< decimal seconds, e.g. 1305031102.175304 (TUM and this project's files)
  kNanoseconds,  ///< integer nanoseconds, e.g. 1403715273262142976 (EuRoC/ASL)
};

/// What reading one sensor stream took in stride; counts so far, for the caller to log.
struct StreamReport {
  std::filesystem::path path;
  std::size_t samples = 0;          ///< rows delivered
  std::size_t repeated_stamps = 0;  ///< rows dropped because they repeat the previous row's stamp
  std::size_t missing_files = 0;    ///< image rows skipped because their image file is absent
};

/// The data rows of a sensor stream file (stamp in field 0), one at a time, with the stamp rules
/// every stream follows: a row whose stamp equals the previous row's is dropped and counted (the
/// earlier row wins); a stamp earlier than the previous row's throws DatasetError (file:line).
class StampedTable {
 public:
  /// Opens `path`; throws DatasetError when it cannot be opened.
  StampedTable(std::filesystem::path path, StampUnit unit);

  /// Advances to the next row with a later stamp; false at end of file.
  bool next();
  /// Stamp of the current row.
  api::Time stamp() const { return stamp_; }
  /// The current row's fields (field 0 is the stamp), for parsing and for fail().
  const TextTable& row() const { return table_; }
  const StreamReport& report() const { return report_; }

 private:
  TextTable table_;
  StampUnit unit_;
  api::Time stamp_;
  bool has_previous_ = false;
  StreamReport report_;
};

}  // namespace slam::io
