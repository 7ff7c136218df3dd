#pragma once
// Helpers of the slam_io tests: a temporary folder per test, file contents, paths of the data.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace slam::io::testing {

inline std::filesystem::path fixture(const std::string& name) {
  return std::filesystem::path(ROBOT_FIXTURES_DIR) / "io" / name;
}

inline std::filesystem::path shared_data(const std::string& name) {
  return std::filesystem::path(ROBOT_SHARED_DATA_DIR) / name;
}

/// A fresh folder for the running test, removed afterwards.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() /
            ("slam_io_" + std::string(info->test_suite_name()) + "_" + info->name() + "_" +
             std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

inline std::string read_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

inline void write_text(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary);
  out << text;
}

/// Runs `f`, expecting a DatasetError whose message contains `part`.
template <class F>
void expect_error_containing(F f, const std::string& part) {
  try {
    f();
    ADD_FAILURE() << "no DatasetError; expected one containing '" << part << "'";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos)
        << "message: " << e.what() << "\nexpected to contain: " << part;
  }
}

}  // namespace slam::io::testing
