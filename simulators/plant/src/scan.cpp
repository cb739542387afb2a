#include <cmath>
#include <random>
#include <sstream>

#include "hullform/plant/plant.hpp"
#include "vertical_rays.hpp"

namespace hullform::plant {
namespace {

std::optional<std::string> check_scanner(const ScannerOptions& o) {
  std::ostringstream out;
  if (!(o.spacing_mm > 0 && std::isfinite(o.spacing_mm))) out << "spacing_mm must be > 0; ";
  if (!(o.point_spacing_mm >= 0 && std::isfinite(o.point_spacing_mm))) {
    out << "point_spacing_mm must be >= 0; ";
  }
  if (!(o.noise_mm >= 0 && std::isfinite(o.noise_mm))) out << "noise_mm must be >= 0; ";
  if (!(o.dropout_fraction >= 0 && o.dropout_fraction <= 1))
    out << "dropout_fraction must be in [0, 1]; ";
  if (!(o.outlier_fraction >= 0 && o.outlier_fraction <= 1))
    out << "outlier_fraction must be in [0, 1]; ";
  if (!(o.outlier_min_mm <= o.outlier_max_mm && std::isfinite(o.outlier_min_mm) &&
        std::isfinite(o.outlier_max_mm))) {
    out << "outlier_min_mm must not exceed outlier_max_mm; ";
  }
  const std::string text = out.str();
  if (text.empty()) return std::nullopt;
  return "scanner options: " + text.substr(0, text.size() - 2);
}

}  // namespace

Result<PlantScan> Plant::scan(const ScannerOptions& options, std::uint64_t seed) const {
  if (auto problem = check_scanner(options)) return make_error(ErrorCode::InvalidInput, *problem);
  const std::vector<Vec3> top = top_face_cell();
  const VerticalRays rays(top, shell_.triangles());
  PlantScan out;
  out.line_spacing_mm = options.spacing_mm;
  out.point_spacing_mm =
      options.point_spacing_mm > 0 ? options.point_spacing_mm : options.spacing_mm;
  // The gantry's grid is fixed to the bed, not to the plate.
  out.x0_mm = std::floor(rays.x_min() / out.point_spacing_mm) * out.point_spacing_mm;
  out.y0_mm = std::floor(rays.y_min() / out.line_spacing_mm) * out.line_spacing_mm;
  const double columns = std::floor((rays.x_max() - out.x0_mm) / out.point_spacing_mm) + 1;
  const double rows = std::floor((rays.y_max() - out.y0_mm) / out.line_spacing_mm) + 1;
  if (columns * rows > 2e7) {
    std::ostringstream msg;
    msg << "scanner options: spacing " << out.line_spacing_mm << " x " << out.point_spacing_mm
        << " mm gives " << columns * rows << " grid points over the plate; at most 2e7";
    return make_error(ErrorCode::InvalidInput, msg.str());
  }
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  const int row_count = static_cast<int>(rows);
  const int column_count = static_cast<int>(columns);
  for (int r = 0; r < row_count; ++r) {
    out.profile_offsets.push_back(out.points_cell_mm.size());
    const double y = out.y0_mm + r * out.line_spacing_mm;
    for (int c = 0; c < column_count; ++c) {
      const double x = out.x0_mm + c * out.point_spacing_mm;
      const auto hit = rays.cast_down(x, y);
      if (!hit) continue;
      // Four draws per point whatever the options: the same seed drops and lifts the same
      // points at any noise level.
      const double drop = unit(rng);
      const double lift = unit(rng);
      const double lift_size = unit(rng);
      const double noise = normal(rng);
      if (drop < options.dropout_fraction) {
        ++out.dropouts;
        continue;
      }
      double z = hit->z;
      if (lift < options.outlier_fraction) {
        z += options.outlier_min_mm + (options.outlier_max_mm - options.outlier_min_mm) * lift_size;
        ++out.outliers;
      } else {
        z += options.noise_mm * noise;
      }
      out.points_cell_mm.emplace_back(x, y, z);
      out.columns.push_back(c);
    }
  }
  out.profile_offsets.push_back(out.points_cell_mm.size());
  return out;
}

}  // namespace hullform::plant
