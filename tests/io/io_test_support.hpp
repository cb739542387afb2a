#pragma once
/// \file
/// Shared helpers of the io tests: per-test temporary directories, file writing, sample
/// surfaces, and comparisons.

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/geometry/bspline_surface.hpp"

namespace hullform::io::test {

/// A fresh directory for one test, removed when the test ends.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string("hullform-io-") + info->test_suite_name() + "-" + info->name();
    for (char& c : name) {
      if (c == '/') c = '_';
    }
    path_ = std::filesystem::temp_directory_path() / (name + "-" + std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }

  [[nodiscard]] const std::filesystem::path& path() const { return path_; }
  [[nodiscard]] std::filesystem::path operator/(std::string_view name) const {
    return path_ / name;
  }

  /// Names of every entry in the directory (to check no temporary file is left behind).
  [[nodiscard]] std::vector<std::string> entries() const {
    std::vector<std::string> out;
    for (const auto& entry : std::filesystem::directory_iterator(path_)) {
      out.push_back(entry.path().filename().string());
    }
    return out;
  }

 private:
  std::filesystem::path path_;
};

inline void write_file(const std::filesystem::path& file, std::string_view bytes) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out.good()) << file;
}

inline std::string read_file(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

/// The names between `opening` and the next ')' or ';' of a message, split at ", " and " or ":
/// the units an error message says the reader accepts.
inline std::vector<std::string> listed_names(const std::string& message, std::string_view opening) {
  const std::size_t open = message.find(opening);
  if (open == std::string::npos) return {};
  const std::size_t first = open + opening.size();
  const std::size_t close = message.find_first_of(");", first);
  if (close == std::string::npos) return {};
  std::string list = message.substr(first, close - first);
  for (std::size_t at = list.find(" or "); at != std::string::npos; at = list.find(" or ")) {
    list.replace(at, 4, ", ");
  }
  std::vector<std::string> names;
  for (std::size_t start = 0; start <= list.size();) {
    const std::size_t end = std::min(list.find(", ", start), list.size());
    names.push_back(list.substr(start, end - start));
    start = end + 2;
  }
  return names;
}

/// A doubly curved bicubic x biquadratic patch, 5 x 4 net, about 400 x 240 mm, with one
/// interior knot each way and awkward doubles (thirds, tiny and huge exponents).
inline geometry::BSplineSurface sample_surface(bool rational = false) {
  const int n_u = 5;
  const int n_v = 4;
  std::vector<geometry::Vec3> points;
  std::vector<double> weights;
  for (int i = 0; i < n_u; ++i) {
    for (int j = 0; j < n_v; ++j) {
      const double x = 100.0 * i + 1.0 / 3.0 * j;
      const double y = 80.0 * j - 0.1 * i;
      const double z = 20.0 * std::sin(0.7 * i) * std::cos(0.9 * j) + 1e-7 * (i + j);
      points.emplace_back(x, y, z);
      if (rational) weights.push_back(1.0 + 0.125 * ((i + j) % 3) + 1e-9 * i);
    }
  }
  return geometry::BSplineSurface(3, 2, {0, 0, 0, 0, 0.45, 1, 1, 1, 1},
                                  {0, 0, 0, 1.0 / 3.0, 1, 1, 1}, n_u, n_v, std::move(points),
                                  std::move(weights));
}

/// Bitwise-equal definitions (same degrees, knots, net and weights).
inline ::testing::AssertionResult same_definition(const geometry::BSplineSurface& a,
                                                  const geometry::BSplineSurface& b) {
  if (a.degree_u() != b.degree_u() || a.degree_v() != b.degree_v()) {
    return ::testing::AssertionFailure() << "degrees differ";
  }
  if (a.count_u() != b.count_u() || a.count_v() != b.count_v()) {
    return ::testing::AssertionFailure()
           << "net sizes differ: " << a.count_u() << "x" << a.count_v() << " vs " << b.count_u()
           << "x" << b.count_v();
  }
  if (a.knots_u() != b.knots_u()) return ::testing::AssertionFailure() << "knots_u differ";
  if (a.knots_v() != b.knots_v()) return ::testing::AssertionFailure() << "knots_v differ";
  if (a.weights() != b.weights()) return ::testing::AssertionFailure() << "weights differ";
  for (std::size_t k = 0; k < a.control_points().size(); ++k) {
    const geometry::Vec3& p = a.control_points()[k];
    const geometry::Vec3& q = b.control_points()[k];
    if (std::memcmp(p.data(), q.data(), sizeof(double) * 3) != 0) {
      return ::testing::AssertionFailure()
             << "control point " << k << " differs: " << p.transpose() << " vs " << q.transpose();
    }
  }
  return ::testing::AssertionSuccess();
}

/// The error of a failed Result, for assertion messages.
template <typename T>
std::string error_of(const Result<T>& result) {
  return result ? std::string("(no error)") : result.error().message;
}

}  // namespace hullform::io::test
