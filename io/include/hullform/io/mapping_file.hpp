#pragma once
/// \file
/// The mapping CSV: one row per node of the design's node grid, written by `hullform map` and
/// read by `hullform plan` (and the cell's planner). Columns, all in the reference frame of
/// paper §5.1.1 (mm):
///
///     i,j,a_x,a_y,a_z,b_x,b_y,b_z,d_x,d_y,d_z,line_distance_mm,case
///
/// a on the design RA, b on the developed plate RB, d on the measured surface RD, the distance
/// from d to the line a b, and the case: inside, margin or none (paper §5.2.2 case 3). Rows come
/// in row-major order (i along u, j along v); every (i, j) of the rows x cols grid appears once.

#include <filesystem>
#include <string_view>

#include "hullform/core/result.hpp"
#include "hullform/geometry/mapping_grid.hpp"

namespace hullform::io {

/// The header line (without the newline).
inline constexpr std::string_view kMappingCsvHeader =
    "i,j,a_x,a_y,a_z,b_x,b_y,b_z,d_x,d_y,d_z,line_distance_mm,case";

/// The CSV text of a grid (exact numbers: reading it back gives the same doubles).
[[nodiscard]] std::string mapping_csv(const geometry::MappingGrid& grid);

/// Writes the CSV atomically.
[[nodiscard]] Result<void> write_mapping_csv(const geometry::MappingGrid& grid,
                                             const std::filesystem::path& file);

/// Parses a mapping CSV; `source` names it in errors ("FILE:LINE:COL: ..."). Errors: a wrong
/// header, a row with a missing/extra/unparsable field, an unknown case, a node given twice or
/// missing from the grid, fewer than 2 x 2 nodes.
[[nodiscard]] Result<geometry::MappingGrid> parse_mapping_csv(std::string_view text,
                                                              std::string_view source);

/// Reads and parses a mapping CSV file.
[[nodiscard]] Result<geometry::MappingGrid> read_mapping_csv(const std::filesystem::path& file);

}  // namespace hullform::io
