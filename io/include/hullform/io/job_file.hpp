#pragma once
/// \file
/// Heating jobs as JSON (hullform heating job v1): what `hullform plan` writes and the
/// heating head's driver, the daemon and the simulators read. Millimetres, seconds,
/// kilowatts, degrees. Field names are stable; readers ignore fields they do not know, so
/// later versions may add fields without breaking them.
///
/// \code
/// {
///   "format": "hullform-heating-job",      // required, exactly this
///   "version": 1,                          // required; a larger version is refused
///   "plate_id": "P-1234",                  // optional, default ""
///   "thickness_mm": 29,                    // required, > 0
///   "cell_from_plate": {                   // required: maps path_plate_mm to path_cell_mm
///     "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],   // rows of a proper rotation
///     "translation_mm": [0, 0, 0]
///   },
///   "turn_over_after": false,              // required: turn the plate over after this job
///   "heating_time_s": 568.1,               // written for the reader; ignored when read
///   "prediction": {                        // optional, all zero when absent
///     "rms_curvature_need_before_per_m": 0.2, "rms_curvature_need_after_per_m": 0.076,
///     "improvement": 0.62, "other_face_passes": 0, "other_face_heating_s": 0
///   },
///   "passes": [                            // required, in execution order
///     {
///       "index": 0,                        // required, equal to the position in the list
///       "kind": "bending",                 // required: "bending" or "shrink"
///       "side": "top",                     // required: "top" or "bottom"
///       "power_kw": 90,                    // required, > 0
///       "speed_mm_s": [10.4, 10.4],        // required, one per segment, > 0
///       "path_plate_mm": [[x, y, z], ...], // required, at least two vertices
///       "path_cell_mm": [[x, y, z], ...],  // required, the same vertices in the cell frame
///       "spacing_mm": 125,                 // optional (0): the strip the pass serves
///       "capped": false,                   // optional: asked more than the slowest speed gives
///       "predicted_angle_deg": 1.0,        // optional (0)
///       "predicted_shrink_mm": 0.147,      // optional (0)
///       "length_mm": 712, "heating_time_s": 68.5   // written for the reader; ignored
///     }
///   ]
/// }
/// \endcode
///
/// Reading checks what a heating head relies on: the rotation is a rotation, each pass has one
/// speed per segment, and path_cell_mm is cell_from_plate applied to path_plate_mm (within
/// 0.01 mm). Errors are InvalidInput naming the file and the field,
/// e.g. "job.json: passes[3].speed_mm_s: expected 4 speeds (one per segment), found 3";
/// malformed JSON names the line and column.

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "hullform/core/result.hpp"
#include "hullform/forming/job.hpp"

namespace hullform::io {

/// The job as a JSON document, fields in the documented order.
[[nodiscard]] nlohmann::ordered_json job_to_json(const forming::HeatingJob& job);

/// job_to_json(job) as text (two-space indent, trailing newline); every number reads back as
/// the same double.
[[nodiscard]] std::string job_to_json_text(const forming::HeatingJob& job);

/// The job in a parsed JSON document; `source_name` prefixes error messages.
[[nodiscard]] Result<forming::HeatingJob> job_from_json(const nlohmann::json& document,
                                                        std::string_view source_name);

/// Parses a job held in memory. Errors: InvalidInput (malformed JSON or job), Unsupported
/// (another format or a later version).
[[nodiscard]] Result<forming::HeatingJob> parse_job_json(std::string_view text,
                                                         std::string_view source_name);

/// Reads a job file. Errors as parse_job_json, and NotFound / IoError for the file.
[[nodiscard]] Result<forming::HeatingJob> read_job_file(const std::filesystem::path& file);

/// Writes job_to_json_text(job) atomically (a temporary file renamed over `file`).
[[nodiscard]] Result<void> write_job_file(const forming::HeatingJob& job,
                                          const std::filesystem::path& file);

}  // namespace hullform::io
