#pragma once
/// \file
/// A cell's process-model constants as YAML (hullform process model v1): the value the
/// planner plans with and calibration updates, persisted per cell between iterations.
///
/// \code
/// kind: process-model                    # hullform process model v1
/// efficiency: 0.6                        # η: share of the head's power entering the plate
/// angle_coefficient: 0.3                 # C_θ
/// shrink_coefficient: 0.3                # C_T
/// longitudinal_shrink_kn_per_j_mm: 0.1   # k_L
/// thermal_diffusivity_mm2_s: 8           # κ_th
/// coil_length_mm: 50                     # w_c
/// expansion_per_heat_mm3_j: 0.002745...  # α / (ρc)
/// youngs_modulus_mpa: 206000             # E
/// calibration_rounds: 3                  # updates these constants carry
/// \endcode
///
/// `kind` is required; every other key is optional and takes the default of
/// forming::ProcessConstants (the research note's starting values). Unknown and duplicate
/// keys are errors, so a misspelt constant is never silently the default. Errors are
/// InvalidInput "FILE:LINE:COL: expected ...", or Unsupported for another kind.

#include <filesystem>
#include <string>
#include <string_view>

#include "hullform/core/result.hpp"
#include "hullform/forming/process_model.hpp"

namespace hullform::io {

/// Parses constants held in memory; `source_name` prefixes error messages.
[[nodiscard]] Result<forming::ProcessConstants> parse_process_model_yaml(
    std::string_view text, std::string_view source_name);

/// The YAML text of the constants, every number written so it reads back as the same double.
[[nodiscard]] std::string process_model_to_yaml(const forming::ProcessConstants& constants);

/// Reads a process-model file. Errors as parse_process_model_yaml, and NotFound / IoError.
[[nodiscard]] Result<forming::ProcessConstants> read_process_model(
    const std::filesystem::path& file);

/// Writes process_model_to_yaml(constants) atomically. InvalidConfig (nothing written) when
/// the constants are not valid (forming::check_constants).
[[nodiscard]] Result<void> write_process_model(const forming::ProcessConstants& constants,
                                               const std::filesystem::path& file);

}  // namespace hullform::io
