#include "file_util.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <system_error>
#include <utility>

#include "slam/io/text_table.hpp"

namespace slam::io::detail {

std::string format_number(double value, std::string_view what) {
  if (!std::isfinite(value)) {
    throw DatasetError("cannot write a non-finite " + std::string(what));
  }
  std::array<char, 64> buf{};
  const auto [ptr, ec] = std::to_chars(buf.data(), buf.data() + buf.size(), value);
  if (ec != std::errc()) throw DatasetError("cannot format " + std::string(what));
  return std::string(buf.data(), ptr);
}

void write_text_file(const std::filesystem::path& path, std::string_view content) {
  const std::filesystem::path tmp = path.string() + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) throw DatasetError(path.string() + ": cannot write file");
  const bool written = std::fwrite(content.data(), 1, content.size(), f) == content.size();
  if (std::fclose(f) != 0 || !written) {
    std::filesystem::remove(tmp);
    throw DatasetError(path.string() + ": write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp);
    throw DatasetError(path.string() + ": cannot rename into place: " + ec.message());
  }
}

LineFile::LineFile(std::filesystem::path path, std::string_view header) : path_(std::move(path)) {
  file_ = std::fopen(path_.c_str(), "wb");
  if (!file_) fail("cannot create file");
  append(header);
}

LineFile::~LineFile() {
  if (file_) std::fclose(file_);
}

void LineFile::append(std::string_view line) {
  if (!file_) fail("file already closed");
  if (std::fwrite(line.data(), 1, line.size(), file_) != line.size() ||
      std::fputc('\n', file_) == EOF) {
    fail("write failed");
  }
}

void LineFile::close() {
  if (!file_) return;
  const bool ok = std::ferror(file_) == 0;
  const bool closed = std::fclose(file_) == 0;
  file_ = nullptr;
  if (!ok || !closed) fail("write failed");
}

void LineFile::fail(const std::string& what) const {
  throw DatasetError(path_.string() + ": " + what);
}

}  // namespace slam::io::detail
