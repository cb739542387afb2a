#include "surface_wire.hpp"

#include <cstdint>
#include <cstring>
#include <utility>
#include <vector>

namespace hullform::io::detail {
namespace {

// Native byte order and sizes: the bytes only ever go from a forked child to its parent.
class WireOut {
 public:
  void i32(std::int32_t v) { raw(&v, sizeof v); }
  void f64(double v) { raw(&v, sizeof v); }
  void str(const std::string& v) {
    u64(v.size());
    bytes_ += v;
  }
  void f64s(const std::vector<double>& v) {
    u64(v.size());
    raw(v.data(), v.size() * sizeof(double));
  }
  void u64(std::uint64_t v) { raw(&v, sizeof v); }
  void raw(const void* p, std::size_t n) {
    if (n > 0) bytes_.append(static_cast<const char*>(p), n);
  }
  [[nodiscard]] std::string finish() {
    bytes_ += "HFEND";
    return std::move(bytes_);
  }

 private:
  std::string bytes_ = "HFWIRE1";
};

class WireIn {
 public:
  explicit WireIn(std::string_view bytes) : bytes_(bytes) {
    ok_ = take(7) == "HFWIRE1" && bytes_.size() >= 5 && bytes_.substr(bytes_.size() - 5) == "HFEND";
    if (ok_) bytes_.remove_suffix(5);
  }
  [[nodiscard]] bool ok() const { return ok_; }
  [[nodiscard]] bool done() const { return ok_ && bytes_.empty(); }
  std::int32_t i32() { return pod<std::int32_t>(); }
  double f64() { return pod<double>(); }
  std::uint64_t u64() { return pod<std::uint64_t>(); }
  std::string str() {
    const std::uint64_t n = u64();
    if (!ok_ || n > bytes_.size()) return fail<std::string>();
    return std::string(take(static_cast<std::size_t>(n)));
  }
  std::vector<double> f64s() {
    const std::uint64_t n = u64();
    if (!ok_ || n > bytes_.size() / sizeof(double)) return fail<std::vector<double>>();
    std::vector<double> out(static_cast<std::size_t>(n));
    if (!out.empty()) {
      std::memcpy(out.data(), take(out.size() * sizeof(double)).data(),
                  out.size() * sizeof(double));
    }
    return out;
  }

 private:
  template <typename T>
  T fail() {
    ok_ = false;
    return T{};
  }
  template <typename T>
  T pod() {
    if (!ok_ || bytes_.size() < sizeof(T)) return fail<T>();
    T v;
    std::memcpy(&v, take(sizeof(T)).data(), sizeof(T));
    return v;
  }
  std::string_view take(std::size_t n) {
    if (n > bytes_.size()) {
      ok_ = false;
      return {};
    }
    const std::string_view out = bytes_.substr(0, n);
    bytes_.remove_prefix(n);
    return out;
  }

  std::string_view bytes_;
  bool ok_ = true;
};

void encode_error(WireOut& out, const Error& error) {
  out.i32(0);
  out.i32(static_cast<std::int32_t>(error.code));
  out.str(error.message);
}

Error garbled(const std::filesystem::path& file) {
  return Error{ErrorCode::Internal, file.string() + ": the reader process sent a garbled answer"};
}

}  // namespace

std::string encode(const Result<int>& result) {
  WireOut out;
  if (!result) {
    encode_error(out, result.error());
  } else {
    out.i32(1);
    out.i32(*result);
  }
  return out.finish();
}

std::string encode(const Result<LoadedSurface>& result) {
  WireOut out;
  if (!result) {
    encode_error(out, result.error());
    return out.finish();
  }
  const LoadedSurface& l = *result;
  const geometry::BSplineSurface& s = l.surface;
  out.i32(1);
  out.i32(s.degree_u());
  out.i32(s.degree_v());
  out.i32(s.count_u());
  out.i32(s.count_v());
  out.f64s(s.knots_u());
  out.f64s(s.knots_v());
  out.u64(s.control_points().size());
  for (const geometry::Vec3& p : s.control_points()) out.raw(p.data(), 3 * sizeof(double));
  out.f64s(s.weights());
  out.i32(l.index);
  out.i32(l.available);
  out.str(l.source_format);
  out.str(l.source_unit);
  out.f64(l.scale_to_mm);
  out.str(l.description);
  return out.finish();
}

template <>
Result<int> decode<int>(std::string_view bytes, const std::filesystem::path& file) {
  WireIn in(bytes);
  const std::int32_t ok = in.i32();
  if (ok == 0) {
    const auto code = static_cast<ErrorCode>(in.i32());
    std::string message = in.str();
    if (!in.done()) return tl::unexpected(garbled(file));
    return make_error(code, std::move(message));
  }
  const std::int32_t count = in.i32();
  if (!in.done()) return tl::unexpected(garbled(file));
  return count;
}

template <>
Result<LoadedSurface> decode<LoadedSurface>(std::string_view bytes,
                                            const std::filesystem::path& file) {
  WireIn in(bytes);
  const std::int32_t ok = in.i32();
  if (ok == 0) {
    const auto code = static_cast<ErrorCode>(in.i32());
    std::string message = in.str();
    if (!in.done()) return tl::unexpected(garbled(file));
    return make_error(code, std::move(message));
  }
  const int p = in.i32(), q = in.i32(), n_u = in.i32(), n_v = in.i32();
  std::vector<double> knots_u = in.f64s();
  std::vector<double> knots_v = in.f64s();
  const std::uint64_t count = in.u64();
  std::vector<geometry::Vec3> points;
  if (in.ok() && count <= bytes.size() / 24) {
    points.reserve(static_cast<std::size_t>(count));
    for (std::uint64_t k = 0; k < count && in.ok(); ++k) {
      const double x = in.f64(), y = in.f64(), z = in.f64();
      points.emplace_back(x, y, z);
    }
  }
  std::vector<double> weights = in.f64s();
  const int index = in.i32(), available = in.i32();
  std::string format = in.str(), unit = in.str();
  const double scale = in.f64();
  std::string description = in.str();
  if (!in.done() || points.size() != count ||
      geometry::BSplineSurface::check_definition(p, q, knots_u, knots_v, n_u, n_v, points,
                                                 weights)) {
    return tl::unexpected(garbled(file));
  }
  return LoadedSurface{geometry::BSplineSurface(p, q, std::move(knots_u), std::move(knots_v), n_u,
                                                n_v, std::move(points), std::move(weights)),
                       index,
                       available,
                       std::move(format),
                       std::move(unit),
                       scale,
                       std::move(description)};
}

}  // namespace hullform::io::detail
