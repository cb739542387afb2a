#include "hullform/sim_cell/pass_buffer.hpp"

#include <string>

namespace hullform::sim_cell {
namespace {

using drivers::Register;
using drivers::RegisterMap;

struct BufferEntries {
  const Register* power = nullptr;
  const Register* path = nullptr;
  const Register* speed = nullptr;
};

Result<BufferEntries> buffer_entries(const RegisterMap& head) {
  BufferEntries e;
  for (auto [name, slot] :
       {std::pair{"pass_power_kw", &e.power}, std::pair{"pass_path_mm", &e.path},
        std::pair{"pass_speed_mm_s", &e.speed}}) {
    auto found = head.get(name);
    if (!found) return tl::unexpected(found.error());
    *slot = *found;
  }
  return e;
}

// The first `count` elements of an array entry, as an entry of their own.
Register first(const Register& reg, int count) {
  Register part = reg;
  part.count = count;
  return part;
}

}  // namespace

Result<PassRegisters> encode_pass(const RegisterMap& head, const forming::HeatingPass& pass) {
  auto entries = buffer_entries(head);
  if (!entries) return tl::unexpected(entries.error());
  const auto points = static_cast<int>(pass.path_cell_mm.size());
  if (points < 2 || points > entries->path->count / 3) {
    return make_error(ErrorCode::InvalidInput, "pass " + std::to_string(pass.index) + " has " +
                                                   std::to_string(points) +
                                                   " vertices; the head's buffer takes 2 to " +
                                                   std::to_string(entries->path->count / 3));
  }
  if (static_cast<int>(pass.speed_mm_s.size()) != points - 1) {
    return make_error(ErrorCode::InvalidInput, "pass " + std::to_string(pass.index) + " has " +
                                                   std::to_string(pass.speed_mm_s.size()) +
                                                   " speeds for " + std::to_string(points - 1) +
                                                   " segments");
  }
  std::vector<double> path;
  path.reserve(static_cast<std::size_t>(3 * points));
  for (const auto& p : pass.path_cell_mm) path.insert(path.end(), {p.x(), p.y(), p.z()});
  const double power[1] = {pass.power_kw};
  auto power_words = drivers::encode_numbers(head, *entries->power, power);
  if (!power_words) return tl::unexpected(power_words.error());
  auto path_words = drivers::encode_numbers(head, first(*entries->path, 3 * points), path);
  if (!path_words) return tl::unexpected(path_words.error());
  auto speed_words =
      drivers::encode_numbers(head, first(*entries->speed, points - 1), pass.speed_mm_s);
  if (!speed_words) return tl::unexpected(speed_words.error());
  PassRegisters out;
  out.index = static_cast<std::uint16_t>(pass.index);
  out.point_count = static_cast<std::uint16_t>(points);
  out.side = pass.side == forming::PlateSide::Top ? 0 : 1;
  out.power_kw = std::move(*power_words);
  out.path_mm = std::move(*path_words);
  out.speed_mm_s = std::move(*speed_words);
  return out;
}

Result<forming::HeatingPass> decode_pass(const RegisterMap& head, const PassRegisters& words) {
  auto entries = buffer_entries(head);
  if (!entries) return tl::unexpected(entries.error());
  const int points = words.point_count;
  if (points < 1) return make_error(ErrorCode::InvalidInput, "pass_point_count is 0");
  const Register path_entry = first(*entries->path, 3 * points);
  const Register speed_entry = first(*entries->speed, points - 1);
  auto power =
      drivers::decode_numbers(head, *entries->power, words.power_kw, entries->power->address);
  if (!power) return tl::unexpected(power.error());
  auto path = drivers::decode_numbers(head, path_entry, words.path_mm, path_entry.address);
  if (!path) return tl::unexpected(path.error());
  forming::HeatingPass pass;
  if (points > 1) {
    auto speeds = drivers::decode_numbers(head, speed_entry, words.speed_mm_s, speed_entry.address);
    if (!speeds) return tl::unexpected(speeds.error());
    pass.speed_mm_s = std::move(*speeds);
  }
  pass.index = words.index;
  pass.side = words.side == 0 ? forming::PlateSide::Top : forming::PlateSide::Bottom;
  pass.power_kw = power->front();
  for (int k = 0; k < points; ++k) {
    const auto at = static_cast<std::size_t>(3 * k);
    pass.path_cell_mm.emplace_back((*path)[at], (*path)[at + 1], (*path)[at + 2]);
  }
  pass.path_plate_mm = pass.path_cell_mm;
  return pass;
}

std::vector<std::uint16_t> pass_record(const PassRegisters& words) {
  std::vector<std::uint16_t> record = {words.index, words.point_count, words.side};
  record.insert(record.end(), words.power_kw.begin(), words.power_kw.end());
  record.insert(record.end(), words.path_mm.begin(), words.path_mm.end());
  record.insert(record.end(), words.speed_mm_s.begin(), words.speed_mm_s.end());
  return record;
}

Result<forming::HeatingJob> job_as_uploaded(const RegisterMap& head,
                                            const forming::HeatingJob& job) {
  forming::HeatingJob out = job;
  for (auto& pass : out.passes) {
    auto words = encode_pass(head, pass);
    if (!words) return tl::unexpected(words.error());
    auto stored = decode_pass(head, *words);
    if (!stored) return tl::unexpected(stored.error());
    // What the wire carries comes from the head; the planner's notes stay.
    pass.index = stored->index;
    pass.side = stored->side;
    pass.power_kw = stored->power_kw;
    pass.path_cell_mm = std::move(stored->path_cell_mm);
    pass.speed_mm_s = std::move(stored->speed_mm_s);
  }
  return out;
}

}  // namespace hullform::sim_cell
