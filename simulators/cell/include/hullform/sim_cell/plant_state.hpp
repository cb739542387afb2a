#pragma once
/// \file
/// The plant's state as files, the truth a test measures a cycle's claims against, written
/// by `hullform-sim serve --state-dir` and `hullform-sim form --state-dir` alike:
/// - `plate.ply`: the face the design describes (the one up at the start), in the cell frame,
///   sampled to at least 10,000 points wherever the plate lies;
/// - `mesh.ply`: the plant's mid-surface mesh, cell frame, vertices to 17 significant digits,
///   so two runs can be compared vertex by vertex;
/// - `state.json`: `passes_run`, the caller's fields, `vertices`, `cell_from_plate` (4 x 4).
/// Each file is written to a temporary name and renamed, so a reader never sees half of one.

#include <filesystem>
#include <nlohmann/json.hpp>

#include "hullform/core/result.hpp"
#include "hullform/plant/plant.hpp"

namespace hullform::sim_cell {

/// Writes the three files into `dir` (created when missing); `fields` (a JSON object) go into
/// state.json after passes_run. IoError naming the file.
[[nodiscard]] Result<void> write_plant_state(const std::filesystem::path& dir,
                                             const plant::Plant& plant,
                                             const nlohmann::ordered_json& fields);

}  // namespace hullform::sim_cell
