#pragma once
// Trajectory builders and small checkers shared by the evaluator's tests.

#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "api/samples.hpp"
#include "slam/geometry/se3.hpp"

namespace slam::eval::testing {

inline api::StampedPose pose_at(double t_s, const Eigen::Vector3d& p,
                                const Eigen::Quaterniond& q = Eigen::Quaterniond::Identity()) {
  api::StampedPose pose;
  pose.t = api::Time::from_seconds(t_s);
  pose.p = p;
  const Eigen::Quaterniond n = q.normalized();
  pose.q_xyzw = Eigen::Vector4d(n.x(), n.y(), n.z(), n.w());
  return pose;
}

inline geometry::SE3 to_se3(const api::StampedPose& pose) {
  return geometry::SE3(
      Eigen::Quaterniond(pose.q_xyzw[3], pose.q_xyzw[0], pose.q_xyzw[1], pose.q_xyzw[2]), pose.p);
}

inline api::StampedPose from_se3(api::Time t, const geometry::SE3& T) {
  api::StampedPose pose;
  pose.t = t;
  pose.p = T.translation();
  const Eigen::Quaterniond& q = T.so3().quaternion();
  pose.q_xyzw = Eigen::Vector4d(q.x(), q.y(), q.z(), q.w());
  return pose;
}

/// T * pose for every pose: the same trajectory seen from another world frame.
inline std::vector<api::StampedPose> moved(const std::vector<api::StampedPose>& poses,
                                           const geometry::SE3& T) {
  std::vector<api::StampedPose> out;
  for (const auto& p : poses) out.push_back(from_se3(p.t, T * to_se3(p)));
  return out;
}

/// A rigid transform far from the identity, used to move estimates into another frame.
inline geometry::SE3 some_rigid_transform() {
  return geometry::SE3(geometry::SO3::exp(Eigen::Vector3d(0.3, -1.2, 2.1)),
                       Eigen::Vector3d(4.0, -7.5, 1.25));
}

/// A 3-D helix with a turning orientation, 30 Hz: a trajectory with extent in every axis.
inline std::vector<api::StampedPose> helix(int n, double t0_s = 100.0) {
  std::vector<api::StampedPose> out;
  for (int i = 0; i < n; ++i) {
    const double t = i / 30.0;
    const Eigen::Vector3d p(2.0 * std::cos(0.4 * t), 1.5 * std::sin(0.4 * t), 0.05 * t);
    const Eigen::Quaterniond q(Eigen::AngleAxisd(0.4 * t, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(0.2 * std::sin(t), Eigen::Vector3d::UnitX()));
    out.push_back(pose_at(t0_s + t, p, q));
  }
  return out;
}

/// Writes a TUM trajectory with 12-digit positions (more than write_tum_trajectory's 9), so that
/// ATE checks at 1e-9 see the evaluator's error, not the file's rounding.
inline void write_precise_tum(const std::filesystem::path& path,
                              const std::vector<api::StampedPose>& poses) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  ASSERT_NE(f, nullptr) << path;
  std::fprintf(f, "# timestamp tx ty tz qx qy qz qw\n");
  for (const auto& p : poses) {
    std::fprintf(f, "%s %.12f %.12f %.12f %.12f %.12f %.12f %.12f\n", p.t.to_string().c_str(),
                 p.p.x(), p.p.y(), p.p.z(), p.q_xyzw[0], p.q_xyzw[1], p.q_xyzw[2], p.q_xyzw[3]);
  }
  ASSERT_EQ(std::fclose(f), 0);
}

inline std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

/// A scratch folder removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() /
            ("slam_eval_" + std::string(info->test_suite_name()) + "_" + info->name() + "_" +
             std::to_string(std::hash<std::string>{}(std::filesystem::current_path().string())));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::filesystem::path operator/(std::string_view name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

/// A strict check that `xml` is well-formed XML for the subset an SVG writer produces: one root
/// element, properly nested and closed tags, quoted attributes, no stray '<' or '&' in text.
/// Returns an empty string when well-formed, else what is wrong.
inline std::string xml_problem(std::string_view xml) {
  std::vector<std::string> stack;
  std::size_t i = 0;
  int roots = 0;
  auto name_char = [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == ':' ||
           c == '.';
  };
  auto check_entities = [](std::string_view text) -> std::string {
    for (std::size_t k = 0; k < text.size(); ++k) {
      if (text[k] == '<') return "'<' in text";
      if (text[k] == '&') {
        const std::size_t semi = text.find(';', k);
        if (semi == std::string_view::npos) return "unterminated entity";
        const std::string_view e = text.substr(k, semi - k + 1);
        if (e != "&amp;" && e != "&lt;" && e != "&gt;" && e != "&quot;" && e != "&apos;") {
          return "unknown entity " + std::string(e);
        }
      }
    }
    return "";
  };
  while (i < xml.size()) {
    if (xml[i] != '<') {
      const std::size_t next = xml.find('<', i);
      const std::string_view text = xml.substr(i, next - i);
      if (stack.empty() && text.find_first_not_of(" \t\r\n") != std::string_view::npos) {
        return "text outside the root element";
      }
      if (auto p = check_entities(text); !p.empty()) return p;
      if (next == std::string_view::npos) break;
      i = next;
      continue;
    }
    if (xml.substr(i, 5) == "<?xml") {
      if (i != 0) return "XML declaration not at the start";
      const std::size_t end = xml.find("?>", i);
      if (end == std::string_view::npos) return "unterminated declaration";
      i = end + 2;
      continue;
    }
    if (xml.substr(i, 4) == "<!--") {
      const std::size_t end = xml.find("-->", i);
      if (end == std::string_view::npos) return "unterminated comment";
      i = end + 3;
      continue;
    }
    const bool closing = i + 1 < xml.size() && xml[i + 1] == '/';
    std::size_t j = i + (closing ? 2 : 1);
    const std::size_t name_start = j;
    while (j < xml.size() && name_char(xml[j])) ++j;
    const std::string name(xml.substr(name_start, j - name_start));
    if (name.empty()) return "tag without a name at offset " + std::to_string(i);
    if (closing) {
      while (j < xml.size() && std::isspace(static_cast<unsigned char>(xml[j]))) ++j;
      if (j >= xml.size() || xml[j] != '>') return "bad closing tag </" + name;
      if (stack.empty() || stack.back() != name) return "mismatched </" + name + ">";
      stack.pop_back();
      i = j + 1;
      continue;
    }
    // Attributes: name="value" or name='value'.
    bool self_closing = false;
    while (true) {
      while (j < xml.size() && std::isspace(static_cast<unsigned char>(xml[j]))) ++j;
      if (j >= xml.size()) return "unterminated tag <" + name;
      if (xml[j] == '>') break;
      if (xml[j] == '/') {
        if (j + 1 >= xml.size() || xml[j + 1] != '>') return "stray '/' in <" + name;
        self_closing = true;
        ++j;
        break;
      }
      const std::size_t a = j;
      while (j < xml.size() && name_char(xml[j])) ++j;
      if (j == a) return "bad attribute in <" + name;
      if (j >= xml.size() || xml[j] != '=') return "attribute without value in <" + name;
      ++j;
      if (j >= xml.size() || (xml[j] != '"' && xml[j] != '\'')) {
        return "unquoted attribute in <" + name;
      }
      const char quote = xml[j];
      const std::size_t end = xml.find(quote, j + 1);
      if (end == std::string_view::npos) return "unterminated attribute in <" + name;
      if (auto p = check_entities(xml.substr(j + 1, end - j - 1)); !p.empty()) return p;
      j = end + 1;
    }
    if (stack.empty() && ++roots > 1) return "more than one root element";
    if (!self_closing) stack.push_back(name);
    i = j + 1;
  }
  if (!stack.empty()) return "unclosed <" + stack.back() + ">";
  if (roots != 1) return "no root element";
  return "";
}

}  // namespace slam::eval::testing
