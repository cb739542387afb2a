#pragma once
/// \file
/// One heating pass as head.yaml's pass buffer carries it (pass_index, pass_point_count,
/// pass_side, pass_power_kw, pass_path_mm, pass_speed_mm_s), encoded and decoded through the
/// register map's codec. The simulated head stores what it decodes from its buffer with
/// decode_pass(); `hullform-sim form` heats each job through job_as_uploaded(), the same
/// functions, so that a job heated offline and one uploaded over Modbus reach the plant as the
/// same values (f32 on the wire).

#include <cstdint>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/drivers/register_map.hpp"
#include "hullform/forming/job.hpp"

namespace hullform::sim_cell {

/// The registers of one pass: the u16 words of index, vertex count and side, and the words of
/// the f32 entries cut to the pass (pass_point_count vertices, one speed fewer).
struct PassRegisters {
  std::uint16_t index = 0;
  std::uint16_t point_count = 0;
  std::uint16_t side = 0;  ///< 0 top, 1 bottom
  std::vector<std::uint16_t> power_kw;
  std::vector<std::uint16_t> path_mm;     ///< x, y, z of each vertex (cell frame)
  std::vector<std::uint16_t> speed_mm_s;  ///< one per segment
};

/// What a client writes for `pass`. NotFound when the map lacks a buffer entry; InvalidInput
/// when the pass has fewer than 2 vertices, more than pass_path_mm holds, a speed count that
/// is not one per segment, or a value that does not fit its entry.
[[nodiscard]] Result<PassRegisters> encode_pass(const drivers::RegisterMap& head,
                                                const forming::HeatingPass& pass);

/// The pass the head stores from its buffer: the values decoded by the map's codec, the path
/// in the cell frame (path_plate_mm the same vertices, the head knows no other frame).
/// InvalidInput when the words do not match the counts; NotFound as encode_pass().
[[nodiscard]] Result<forming::HeatingPass> decode_pass(const drivers::RegisterMap& head,
                                                       const PassRegisters& words);

/// The pass's record as head.yaml's header defines it for CRC-32: index, count, side, power,
/// the vertices, the speeds.
[[nodiscard]] std::vector<std::uint16_t> pass_record(const PassRegisters& words);

/// `job` as the head runs it once uploaded: every pass through encode_pass() and decode_pass(),
/// the fields the wire does not carry (kind, predictions) kept. Errors as encode_pass(),
/// naming the pass.
[[nodiscard]] Result<forming::HeatingJob> job_as_uploaded(const drivers::RegisterMap& head,
                                                          const forming::HeatingJob& job);

}  // namespace hullform::sim_cell
