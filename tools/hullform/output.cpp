#include "output.hpp"

#include <charconv>

namespace hullform::tools {

void append_exact(std::string& out, double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  out.append(buffer, result.ptr);
}

std::string exact(double value) {
  std::string out;
  append_exact(out, value);
  return out;
}

std::string matrix_rows(const Eigen::Isometry3d& transform) {
  const Eigen::Matrix4d m = transform.matrix();
  std::string out = "[";
  for (int r = 0; r < 4; ++r) {
    out += r == 0 ? "[" : ", [";
    for (int c = 0; c < 4; ++c) {
      if (c > 0) out += ", ";
      append_exact(out, m(r, c));
    }
    out += "]";
  }
  return out + "]";
}

bool write_all(std::FILE* file, const std::string& text) {
  return std::fwrite(text.data(), 1, text.size(), file) == text.size();
}

}  // namespace hullform::tools
