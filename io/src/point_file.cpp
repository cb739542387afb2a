// Point files: dispatch on extension, and the writers.

#include "hullform/io/point_file.hpp"

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>

#include "file_util.hpp"

namespace hullform::io {
namespace {

constexpr std::size_t kChunk = std::size_t{1} << 16;

Result<void> check_finite(const std::vector<geometry::Vec3>& points,
                          const std::filesystem::path& file) {
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite()) {
      return make_error(ErrorCode::InvalidInput, file.string() + ": point " + std::to_string(i) +
                                                     " is not finite; nothing was written");
    }
  }
  return {};
}

void append_xyz_line(std::string& out, const geometry::Vec3& p) {
  detail::append_double(out, p.x());
  out.push_back(' ');
  detail::append_double(out, p.y());
  out.push_back(' ');
  detail::append_double(out, p.z());
  out.push_back('\n');
}

Result<void> write_xyz_lines(detail::AtomicWriter& writer,
                             const std::vector<geometry::Vec3>& points) {
  std::string chunk;
  chunk.reserve(kChunk + 128);
  for (const geometry::Vec3& p : points) {
    append_xyz_line(chunk, p);
    if (chunk.size() >= kChunk) {
      if (auto ok = writer.write(chunk); !ok) return ok;
      chunk.clear();
    }
  }
  return writer.write(chunk);
}

}  // namespace

Result<std::vector<geometry::Vec3>> read_points(const std::filesystem::path& file) {
  const std::string ext = detail::lower_extension(file);
  const bool text = ext == ".xyz" || ext == ".txt" || ext == ".csv" || ext == ".asc";
  const bool ply = ext == ".ply";
  if (!text && !ply) {
    return make_error(ErrorCode::Unsupported, file.string() + ": unknown point file type '" + ext +
                                                  "' (expected .xyz, .txt, .csv, .asc or .ply)");
  }
  auto input = detail::InputFile::open(file);
  if (!input) return tl::unexpected(input.error());
  const std::string name = file.string();
  return text ? parse_points_text(input->bytes(), name) : parse_ply(input->bytes(), name);
}

Result<void> write_points_xyz(const std::vector<geometry::Vec3>& points,
                              const std::filesystem::path& file) {
  if (auto finite = check_finite(points, file); !finite) return finite;
  auto writer = detail::AtomicWriter::create(file);
  if (!writer) return tl::unexpected(writer.error());
  if (auto ok = write_xyz_lines(*writer, points); !ok) return ok;
  return writer->commit();
}

Result<void> write_points_ply(const std::vector<geometry::Vec3>& points,
                              const std::filesystem::path& file, bool binary) {
  if (auto finite = check_finite(points, file); !finite) return finite;
  auto writer = detail::AtomicWriter::create(file);
  if (!writer) return tl::unexpected(writer.error());
  std::string header = "ply\nformat ";
  header += binary ? "binary_little_endian" : "ascii";
  header += " 1.0\ncomment hullform points, millimetres\nelement vertex ";
  header += std::to_string(points.size());
  header += "\nproperty double x\nproperty double y\nproperty double z\nend_header\n";
  if (auto ok = writer->write(header); !ok) return ok;
  if (!binary) {
    if (auto ok = write_xyz_lines(*writer, points); !ok) return ok;
    return writer->commit();
  }
  std::string chunk;
  chunk.reserve(kChunk + 24);
  for (const geometry::Vec3& p : points) {
    for (int k = 0; k < 3; ++k) {
      std::uint64_t bits = std::bit_cast<std::uint64_t>(p[k]);
      if constexpr (std::endian::native == std::endian::big) bits = __builtin_bswap64(bits);
      char bytes[8];
      std::memcpy(bytes, &bits, 8);
      chunk.append(bytes, 8);
    }
    if (chunk.size() >= kChunk) {
      if (auto ok = writer->write(chunk); !ok) return ok;
      chunk.clear();
    }
  }
  if (auto ok = writer->write(chunk); !ok) return ok;
  return writer->commit();
}

}  // namespace hullform::io
