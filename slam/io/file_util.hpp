#pragma once
// Private helpers of slam_io shared by the writers (not installed, not for other modules).

#include <cstdio>
#include <filesystem>
#include <string>
#include <string_view>

namespace slam::io::detail {

/// The shortest decimal text that reads back as exactly `value` (std::to_chars), e.g. "0.1",
/// "-2.5e-07". Deterministic. Throws DatasetError for a non-finite value, naming `what`.
std::string format_number(double value, std::string_view what);

/// Writes `content` to `path` through a temporary file renamed into place, so a reader never sees
/// a half-written file. Throws DatasetError on failure.
void write_text_file(const std::filesystem::path& path, std::string_view content);

/// A text file opened for appending lines one at a time (DatasetWriter's streams).
class LineFile {
 public:
  /// Creates (truncates) `path` and writes `header` (a comment line, without newline) first.
  LineFile(std::filesystem::path path, std::string_view header);
  ~LineFile();
  LineFile(const LineFile&) = delete;
  LineFile& operator=(const LineFile&) = delete;

  void append(std::string_view line);
  /// Flushes and closes; throws DatasetError when anything failed to reach the disk.
  void close();

 private:
  void fail(const std::string& what) const;
  std::filesystem::path path_;
  std::FILE* file_ = nullptr;
};

}  // namespace slam::io::detail
