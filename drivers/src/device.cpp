#include "hullform/drivers/device.hpp"

#include <algorithm>
#include <cctype>

namespace hullform::drivers {
namespace {

bool retryable(const Error& e) {
  return e.code == ErrorCode::Unavailable || e.code == ErrorCode::Timeout;
}

Result<const Register*> writable(const RegisterMap& map, std::string_view name) {
  auto reg = map.get(name);
  if (!reg) return tl::unexpected(reg.error());
  if ((*reg)->table != Table::holding || (*reg)->access != Access::read_write)
    return make_error(ErrorCode::InvalidConfig, map.source + ": " + std::string(name) +
                                                    " is not a writable holding register");
  return *reg;
}

// True when every address of [first, last] of `table` belongs to an entry of the map.
bool fully_mapped(const RegisterMap& map, Table table, int first, int last) {
  std::vector<bool> owned(static_cast<std::size_t>(last - first + 1), false);
  for (const Register& r : map.registers) {
    if (r.table != table) continue;
    for (int a = std::max<int>(first, r.address); a <= std::min(last, r.last_address()); ++a)
      owned[static_cast<std::size_t>(a - first)] = true;
  }
  return std::all_of(owned.begin(), owned.end(), [](bool b) { return b; });
}

Error prefixed(const Error& e, const std::string& what) {
  return Error{e.code, what + ": " + e.message};
}

}  // namespace

std::string DeviceIo::where() const {
  return session_.endpoint() + " unit " + std::to_string(unit_) + " (" + map_.device + ")";
}

Result<std::vector<double>> DeviceIo::numbers(std::string_view name) {
  auto reg = map_.get(name);
  if (!reg) return tl::unexpected(reg.error());
  const Register& r = **reg;
  if (is_bit_table(r.table)) {
    auto bits = session_.read_bits(unit_, r.table, r.address, r.size());
    if (!bits) return tl::unexpected(bits.error());
    return std::vector<double>(bits->begin(), bits->end());
  }
  auto words = session_.read_registers(unit_, r.table, r.address, r.size());
  if (!words) return tl::unexpected(words.error());
  return decode_numbers(map_, r, *words, r.address);
}

Result<double> DeviceIo::number(std::string_view name) {
  auto values = numbers(name);
  if (!values) return tl::unexpected(values.error());
  return values->front();
}

Result<bool> DeviceIo::bit(std::string_view name) {
  auto value = number(name);
  if (!value) return tl::unexpected(value.error());
  return *value != 0;
}

Result<std::map<std::string, std::vector<double>>> DeviceIo::numbers_of(
    const std::vector<std::string_view>& names) {
  std::vector<const Register*> regs;
  for (const std::string_view n : names) {
    auto reg = map_.get(n);
    if (!reg) return tl::unexpected(reg.error());
    if (is_bit_table((*reg)->table) || (!regs.empty() && (*reg)->table != regs.front()->table))
      return make_error(ErrorCode::Internal, "numbers(): registers of one register table only");
    regs.push_back(*reg);
  }
  // One read per gapless run: a device refuses a read that touches an address outside its
  // map.
  std::sort(regs.begin(), regs.end(),
            [](const Register* a, const Register* b) { return a->address < b->address; });
  std::map<std::string, std::vector<double>> out;
  for (std::size_t begin = 0; begin < regs.size();) {
    std::size_t end = begin + 1;
    int last = regs[begin]->last_address();
    while (end < regs.size() && fully_mapped(map_, regs[begin]->table, last + 1,
                                             std::max(last + 1, regs[end]->last_address()))) {
      last = std::max(last, regs[end]->last_address());
      ++end;
    }
    const int first = regs[begin]->address;
    auto words = session_.read_registers(unit_, regs[begin]->table, first, last - first + 1);
    if (!words) return tl::unexpected(words.error());
    for (std::size_t k = begin; k < end; ++k) {
      auto values = decode_numbers(map_, *regs[k], *words, static_cast<std::uint16_t>(first));
      if (!values) return tl::unexpected(values.error());
      out[regs[k]->name] = std::move(*values);
    }
    begin = end;
  }
  return out;
}

Result<void> DeviceIo::write(std::string_view name, std::span<const double> values) {
  auto reg = writable(map_, name);
  if (!reg) return tl::unexpected(reg.error());
  auto words = encode_numbers(map_, **reg, values);
  if (!words) return tl::unexpected(words.error());
  return session_.write_registers(unit_, (*reg)->address, *words);
}

std::vector<RegisterValue> DeviceIo::read_all() {
  std::vector<RegisterValue> out;
  for (const Register& r : map_.registers) {
    RegisterValue v;
    v.reg = &r;
    Result<void> ok;
    if (r.type == ValueType::ascii) {
      auto words = session_.read_registers(unit_, r.table, r.address, r.size());
      if (words) {
        auto text = decode_text(r, *words, r.address);
        if (text)
          v.text = *text;
        else
          ok = tl::unexpected(text.error());
      } else {
        ok = tl::unexpected(words.error());
      }
    } else {
      auto values = numbers(r.name);
      if (values) {
        v.numbers = std::move(*values);
        if (!labels(r).empty() && v.numbers.size() == 1)
          v.text = label_text(r, static_cast<long long>(v.numbers.front()));
      } else {
        ok = tl::unexpected(values.error());
      }
    }
    v.sample.at = SteadyClock::now();
    v.sample.quality = ok ? Quality::good : Quality::bad;
    if (!ok) v.error = ok.error().message;
    out.push_back(std::move(v));
  }
  return out;
}

// === Commands

Result<int> code_of(const RegisterMap& map, std::string_view reg_name, std::string_view text) {
  auto reg = map.get(reg_name);
  if (!reg) return tl::unexpected(reg.error());
  for (const Label& l : labels(**reg)) {
    if (l.text.rfind(text, 0) == 0 &&
        (l.text.size() == text.size() ||
         !std::isalpha(static_cast<unsigned char>(l.text[text.size()]))))
      return l.value;
  }
  return make_error(ErrorCode::InvalidConfig, map.source + ":" + std::to_string((*reg)->line) +
                                                  ": " + std::string(reg_name) +
                                                  " lists no code '" + std::string(text) + "'");
}

namespace {

// The write of a command. When the arguments, `command` and `command_seq` lie in one gapless
// range, one write from the lowest argument to command_seq, over the current holding values
// (arguments of other commands keep what they hold). A device refuses writes that touch an
// address outside its map, so across a gap the arguments go first, each in its own write,
// then `command` and `command_seq` together.
Result<void> write_command(DeviceIo& io, const Command& c) {
  const RegisterMap& map = io.map();
  auto cmd = writable(map, "command");
  if (!cmd) return tl::unexpected(cmd.error());
  auto seq = writable(map, "command_seq");
  if (!seq) return tl::unexpected(seq.error());
  if ((*seq)->address != (*cmd)->last_address() + 1)
    return make_error(ErrorCode::InvalidConfig,
                      map.source + ": command_seq must follow command, for one write of both");
  int first = (*cmd)->address;
  std::vector<std::pair<const Register*, std::vector<std::uint16_t>>> encoded;
  for (const auto& [name, values] : c.arguments) {
    auto reg = writable(map, name);
    if (!reg) return tl::unexpected(reg.error());
    auto words = encode_numbers(map, **reg, values);
    if (!words) return tl::unexpected(prefixed(words.error(), name));
    first = std::min<int>(first, (*reg)->address);
    encoded.emplace_back(*reg, std::move(*words));
  }
  const int last = (*seq)->last_address();
  const bool one_write =
      fully_mapped(map, Table::holding, first, last) && last - first + 1 <= kMaxWriteRegisters;
  std::vector<std::uint16_t> block;
  if (one_write) {
    auto current = io.session().read_registers(io.unit(), Table::holding, first, last - first + 1);
    if (!current) return tl::unexpected(current.error());
    block = std::move(*current);
  } else {
    for (const auto& [reg, words] : encoded) {
      if (auto w = io.session().write_registers(io.unit(), reg->address, words); !w)
        return tl::unexpected(prefixed(w.error(), reg->name));
    }
    first = (*cmd)->address;
    block.assign(static_cast<std::size_t>(last - first + 1), 0);
    encoded.clear();
  }
  for (const auto& [reg, words] : encoded)
    std::copy(words.begin(), words.end(), block.begin() + (reg->address - first));
  block[static_cast<std::size_t>((*cmd)->address - first)] = static_cast<std::uint16_t>(c.code);
  block[static_cast<std::size_t>((*seq)->address - first)] = c.seq;
  return io.session().write_registers(io.unit(), first, block);
}

}  // namespace

Result<Command> send_command(DeviceIo& io, std::string_view name,
                             std::map<std::string, std::vector<double>> arguments) {
  auto code = code_of(io.map(), "command", name);
  if (!code) return tl::unexpected(code.error());
  auto ack = io.number("command_ack_seq");
  if (!ack) return tl::unexpected(prefixed(ack.error(), std::string(name)));
  Command c;
  c.name = std::string(name);
  c.code = *code;
  c.seq = static_cast<std::uint16_t>(static_cast<int>(*ack) % 65535 + 1);  // 0 is never used
  c.arguments = std::move(arguments);
  if (auto w = write_command(io, c); !w) return tl::unexpected(prefixed(w.error(), c.name));
  return c;
}

Result<CommandOutcome> resend(DeviceIo& io, const Command& command) {
  auto ack = io.number("command_ack_seq");
  if (!ack) return tl::unexpected(ack.error());
  CommandOutcome out;
  out.seq = command.seq;
  if (static_cast<std::uint16_t>(*ack) == command.seq) {
    out.written = false;  // the device took it before the link dropped
    return out;
  }
  if (auto w = write_command(io, command); !w) return tl::unexpected(w.error());
  return out;
}

Result<CommandOutcome> wait_command(DeviceIo& io, std::uint16_t seq,
                                    std::chrono::milliseconds timeout,
                                    std::chrono::milliseconds poll) {
  auto busy = code_of(io.map(), "command_result", "busy");
  auto done = code_of(io.map(), "command_result", "done");
  if (!busy) return tl::unexpected(busy.error());
  if (!done) return tl::unexpected(done.error());
  const auto result_reg = *io.map().get("command_result");
  const auto reason_reg = *io.map().get("command_reason");
  const auto until = SteadyClock::now() + timeout;
  std::optional<Error> last;
  bool echoed = false;  // the device has shown this command's number
  while (SteadyClock::now() < until) {
    auto r = io.numbers_of({"command_ack_seq", "command_result", "command_reason"});
    if (!r) {
      if (!retryable(r.error())) return tl::unexpected(r.error());
      last = r.error();
    } else if (const auto ack = static_cast<std::uint16_t>(r->at("command_ack_seq").front());
               echoed && ack != seq) {
      // Only a device that lost its memory (a power cycle) goes back on a number it echoed:
      // the command will never end, so waiting on is pointless.
      return make_error(ErrorCode::DeviceFault,
                        io.where() + ": command " + std::to_string(seq) +
                            " was forgotten by the device (its echo went back to " +
                            std::to_string(ack) + ": a power cycle?)");
    } else if (ack == seq) {
      echoed = true;
      const int result = static_cast<int>(r->at("command_result").front());
      if (result != *busy) {
        CommandOutcome out;
        out.seq = seq;
        out.result = label_text(*result_reg, result);
        if (result != *done) {
          out.reason =
              label_text(*reason_reg, static_cast<long long>(r->at("command_reason").front()));
          return make_error(ErrorCode::DeviceFault, io.where() + ": command " +
                                                        std::to_string(seq) + " " + out.result +
                                                        ": " + out.reason);
        }
        return out;
      }
    }
    if (!io.session().wait(poll)) return make_error(ErrorCode::Unavailable, "link stopped");
  }
  return make_error(ErrorCode::Timeout, io.where() + ": command " + std::to_string(seq) +
                                            " not done in time" +
                                            (last ? " (" + last->message + ")" : std::string()));
}

Result<CommandOutcome> run_command(DeviceIo& io, std::string_view name,
                                   std::map<std::string, std::vector<double>> arguments,
                                   std::chrono::milliseconds timeout) {
  auto c = send_command(io, name, std::move(arguments));
  if (!c) return tl::unexpected(c.error());
  return wait_command(io, c->seq, timeout);
}

Result<void> attach_heartbeat(Link& link, const RegisterMap& map, int unit,
                              std::chrono::milliseconds period) {
  auto reg = writable(map, "host_heartbeat");
  if (!reg) return tl::unexpected(reg.error());
  link.add_heartbeat(unit, (*reg)->address, period);
  return {};
}

// === Gantry

Result<CommandOutcome> gantry_home(DeviceIo& io, std::chrono::milliseconds timeout) {
  return run_command(io, "home", {}, timeout);
}

Result<CommandOutcome> gantry_move(DeviceIo& io, double x_mm, double y_mm, double speed_mm_s,
                                   std::chrono::milliseconds timeout) {
  return run_command(
      io, "move", {{"move_x_mm", {x_mm}}, {"move_y_mm", {y_mm}}, {"move_speed_mm_s", {speed_mm_s}}},
      timeout);
}

Result<ScanResult> gantry_scan(DeviceIo& io, const ScanArea& a, std::chrono::milliseconds timeout) {
  auto done = run_command(io, "scan",
                          {{"scan_x0_mm", {a.x0_mm}},
                           {"scan_y0_mm", {a.y0_mm}},
                           {"scan_x1_mm", {a.x1_mm}},
                           {"scan_y1_mm", {a.y1_mm}},
                           {"scan_line_spacing_mm", {a.line_spacing_mm}},
                           {"scan_point_spacing_mm", {a.point_spacing_mm}}},
                          timeout);
  if (!done) return tl::unexpected(done.error());
  return gantry_collect(io);
}

namespace {

struct Page {
  int points = 0;
  std::vector<std::uint16_t> records;  // 7 registers a point: x, y, z (f32), profile
};

// One page read: select it, read the buffer, check the echo and the CRC-32.
Result<Page> read_page(DeviceIo& io, int page, int per_page) {
  const RegisterMap& map = io.map();
  const Register& echo = **map.get("scan_page_echo");
  const Register& xyz = **map.get("scan_page_xyz_mm");
  const Register& profile = **map.get("scan_page_profile");
  const double select = page;
  if (auto w = io.write("scan_page", std::span(&select, 1)); !w) return tl::unexpected(w.error());
  const Block block = span_of(echo, profile);
  auto words = io.session().read_registers(io.unit(), Table::input, block.address, block.count);
  if (!words) return tl::unexpected(words.error());
  auto number = [&](const char* name) {
    return decode_numbers(map, **map.get(name), *words, block.address)->front();
  };
  if (static_cast<int>(number("scan_page_echo")) != page)
    return make_error(ErrorCode::Unavailable,
                      io.where() + ": scan page " + std::to_string(page) + ": stale page (echo " +
                          std::to_string(static_cast<int>(number("scan_page_echo"))) + ")");
  Page out;
  out.points = static_cast<int>(number("scan_page_points"));
  if (out.points > per_page || out.points > profile.count)
    return make_error(ErrorCode::InvalidInput, io.where() + ": scan page " + std::to_string(page) +
                                                   " claims " + std::to_string(out.points) +
                                                   " points");
  const int xyz_words = xyz.element_size() * 3;
  for (int i = 0; i < out.points; ++i) {
    const auto* p = words->data() + (xyz.address - block.address) + i * xyz_words;
    out.records.insert(out.records.end(), p, p + xyz_words);
    out.records.push_back((*words)[static_cast<std::size_t>(profile.address - block.address + i)]);
  }
  const auto crc = static_cast<std::uint32_t>(number("scan_page_crc32"));
  if (crc32_registers(out.records) != crc)
    return make_error(ErrorCode::Unavailable,
                      io.where() + ": scan page " + std::to_string(page) + ": CRC-32 mismatch");
  return out;
}

}  // namespace

Result<ScanResult> gantry_collect(DeviceIo& io, int page_attempts) {
  const RegisterMap& map = io.map();
  auto header = io.numbers_of({"scan_point_count", "scan_profile_count", "scan_page_count",
                               "scan_points_per_page", "scan_crc32"});
  if (!header) return tl::unexpected(prefixed(header.error(), "scan header"));
  const auto count = static_cast<std::size_t>(header->at("scan_point_count").front());
  const int pages = static_cast<int>(header->at("scan_page_count").front());
  const int per_page = static_cast<int>(header->at("scan_points_per_page").front());
  const auto crc = static_cast<std::uint32_t>(header->at("scan_crc32").front());
  ScanResult out;
  out.pages = pages;
  out.profiles = static_cast<int>(header->at("scan_profile_count").front());
  std::vector<std::uint16_t> records;
  records.reserve(count * 7);
  for (int page = 0; page < pages; ++page) {
    Result<Page> got = make_error(ErrorCode::Internal, "no attempt");
    for (int attempt = 0; attempt < page_attempts; ++attempt) {
      if (attempt > 0) ++out.pages_reread;
      got = read_page(io, page, per_page);
      if (got || !retryable(got.error())) break;
    }
    if (!got) return tl::unexpected(got.error());
    records.insert(records.end(), got->records.begin(), got->records.end());
  }
  if (records.size() != count * 7)
    return make_error(ErrorCode::InvalidInput,
                      io.where() + ": scan pages hold " + std::to_string(records.size() / 7) +
                          " points, scan_point_count says " + std::to_string(count));
  out.crc32 = crc32_registers(records);
  if (out.crc32 != crc)
    return make_error(ErrorCode::InvalidInput, io.where() + ": scan CRC-32 mismatch");
  // Decode through the map: one point is x, y, z of scan_page_xyz_mm.
  const Register& xyz = **map.get("scan_page_xyz_mm");
  Register one = xyz;
  one.count = 3;
  out.points_mm.reserve(count);
  out.profile.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    const std::span<const std::uint16_t> rec(records.data() + i * 7, 6);
    auto v = decode_numbers(map, one, rec, one.address);
    if (!v) return tl::unexpected(v.error());
    out.points_mm.push_back({(*v)[0], (*v)[1], (*v)[2]});
    out.profile.push_back(records[i * 7 + 6]);
  }
  return out;
}

// === Head

namespace {

struct PassWords {
  // Writes of gapless runs of entries (a device refuses a write across a gap of its map).
  std::vector<std::pair<int, std::vector<std::uint16_t>>> writes;
  std::vector<std::uint16_t> record;  // the CRC-32 record of the map's header
};

void add_write(PassWords& w, const Register& reg, std::span<const std::uint16_t> words) {
  if (!w.writes.empty()) {
    auto& [address, last] = w.writes.back();
    if (address + static_cast<int>(last.size()) == reg.address) {
      last.insert(last.end(), words.begin(), words.end());
      return;
    }
  }
  w.writes.emplace_back(reg.address, std::vector<std::uint16_t>(words.begin(), words.end()));
}

Result<PassWords> encode_pass(const RegisterMap& map, const HeadPass& pass) {
  auto reg = [&](const char* name) { return map.get(name); };
  for (const char* n : {"pass_index", "pass_point_count", "pass_side", "pass_power_kw",
                        "pass_path_mm", "pass_speed_mm_s"})
    if (!reg(n)) return tl::unexpected(reg(n).error());
  const Register& index = **reg("pass_index");
  const Register& count = **reg("pass_point_count");
  const Register& side = **reg("pass_side");
  const Register& power = **reg("pass_power_kw");
  const Register& path = **reg("pass_path_mm");
  const Register& speed = **reg("pass_speed_mm_s");
  const int n = static_cast<int>(pass.path_mm.size());
  if (n < 2 || n * 3 > path.count || n - 1 > speed.count ||
      static_cast<int>(pass.speed_mm_s.size()) != n - 1)
    return make_error(ErrorCode::InvalidInput,
                      "pass " + std::to_string(pass.index) + ": " + std::to_string(n) +
                          " vertices and " + std::to_string(pass.speed_mm_s.size()) +
                          " speeds do not fit the head (2.." + std::to_string(path.count / 3) +
                          " vertices, one speed a segment)");
  PassWords w;
  auto enc = [&](const Register& r,
                 std::vector<double> values) -> Result<std::vector<std::uint16_t>> {
    values.resize(static_cast<std::size_t>(r.count), 0.0);
    auto e = encode_numbers(map, r, values);
    if (!e) return tl::unexpected(prefixed(e.error(), "pass " + std::to_string(pass.index)));
    return e;
  };
  auto i = enc(index, {double(pass.index)});
  auto c = enc(count, {double(n)});
  auto s = enc(side, {double(pass.side)});
  auto p = enc(power, {pass.power_kw});
  std::vector<double> coords;
  for (const auto& v : pass.path_mm) coords.insert(coords.end(), v.begin(), v.end());
  auto xyz = enc(path, coords);
  auto v = enc(speed, pass.speed_mm_s);
  for (auto* r : {&i, &c, &s, &p, &xyz, &v})
    if (!*r) return tl::unexpected(r->error());
  const std::span<const std::uint16_t> path_words(
      xyz->data(), static_cast<std::size_t>(n * 3 * path.element_size()));
  const std::span<const std::uint16_t> speed_words(
      v->data(), static_cast<std::size_t>((n - 1) * speed.element_size()));
  add_write(w, index, *i);
  add_write(w, count, *c);
  add_write(w, side, *s);
  add_write(w, power, *p);
  add_write(w, path, path_words);
  add_write(w, speed, speed_words);
  for (const auto* words : {&*i, &*c, &*s, &*p})
    w.record.insert(w.record.end(), words->begin(), words->end());
  w.record.insert(w.record.end(), path_words.begin(), path_words.end());
  w.record.insert(w.record.end(), speed_words.begin(), speed_words.end());
  return w;
}

}  // namespace

Result<std::uint32_t> pass_crc32(const RegisterMap& map, const HeadPass& pass) {
  auto w = encode_pass(map, pass);
  if (!w) return tl::unexpected(w.error());
  return crc32_registers(w->record);
}

Result<std::uint32_t> job_crc32(const RegisterMap& map, const HeadJob& job) {
  std::uint32_t crc = 0;
  for (const HeadPass& pass : job.passes) {
    auto w = encode_pass(map, pass);
    if (!w) return tl::unexpected(w.error());
    crc = crc32_registers(w->record, crc);
  }
  return crc;
}

Result<void> head_upload(DeviceIo& io, const HeadJob& job, std::chrono::milliseconds timeout) {
  const RegisterMap& map = io.map();
  auto total = job_crc32(map, job);
  if (!total) return tl::unexpected(total.error());
  auto begun = run_command(
      io, "begin job",
      {{"job_id", {double(job.job_id)}}, {"job_pass_count", {double(job.passes.size())}}}, timeout);
  if (!begun) return tl::unexpected(begun.error());
  for (const HeadPass& pass : job.passes) {
    auto w = encode_pass(map, pass);
    if (!w) return tl::unexpected(w.error());
    const std::uint32_t crc = crc32_registers(w->record);
    bool stored = false;
    for (int attempt = 0; attempt < 3 && !stored; ++attempt) {
      for (const auto& [address, words] : w->writes) {
        if (auto r = io.session().write_registers(io.unit(), address, words); !r)
          return tl::unexpected(prefixed(r.error(), "pass " + std::to_string(pass.index)));
      }
      auto done = run_command(io, "store pass", {}, timeout);
      if (!done) return tl::unexpected(done.error());
      auto echo = io.numbers_of({"last_stored_pass", "last_stored_pass_crc32"});
      if (!echo) return tl::unexpected(echo.error());
      stored = static_cast<int>(echo->at("last_stored_pass").front()) == pass.index &&
               static_cast<std::uint32_t>(echo->at("last_stored_pass_crc32").front()) == crc;
    }
    if (!stored)
      return make_error(ErrorCode::DeviceFault, io.where() + ": pass " +
                                                    std::to_string(pass.index) +
                                                    " stored three times with a wrong CRC-32");
  }
  auto back = io.numbers_of({"stored_job_id", "stored_pass_count", "stored_job_crc32"});
  if (!back) return tl::unexpected(back.error());
  if (static_cast<std::uint32_t>(back->at("stored_job_id").front()) != job.job_id ||
      static_cast<std::size_t>(back->at("stored_pass_count").front()) != job.passes.size() ||
      static_cast<std::uint32_t>(back->at("stored_job_crc32").front()) != *total)
    return make_error(ErrorCode::DeviceFault,
                      io.where() + ": the stored job does not read back as uploaded (job " +
                          std::to_string(job.job_id) + ")");
  auto verified = run_command(io, "verify", {{"job_crc32", {double(*total)}}}, timeout);
  if (!verified) return tl::unexpected(verified.error());
  return {};
}

Result<Command> head_start(DeviceIo& io, int start_pass, int count) {
  return send_command(
      io, "start", {{"start_pass", {double(start_pass)}}, {"start_pass_count", {double(count)}}});
}

Result<CommandOutcome> head_abort(DeviceIo& io, std::chrono::milliseconds timeout) {
  return run_command(io, "abort", {}, timeout);
}

Result<HeadProgress> head_progress(DeviceIo& io) {
  auto p = io.numbers_of({"state", "alarm_word", "run_job_id", "run_pass_index", "run_fraction",
                          "last_done_pass", "passes_done"});
  if (!p) return tl::unexpected(p.error());
  auto heater = io.bit("heater_on");
  if (!heater) return tl::unexpected(heater.error());
  const RegisterMap& map = io.map();
  HeadProgress out;
  out.job_id = static_cast<std::uint32_t>(p->at("run_job_id").front());
  out.pass = static_cast<int>(p->at("run_pass_index").front());
  out.fraction = p->at("run_fraction").front();
  out.passes_done = static_cast<int>(p->at("passes_done").front());
  const int last = static_cast<int>(p->at("last_done_pass").front());
  out.last_done_pass = last == 65535 ? -1 : last;
  out.state = label_text(**map.get("state"), static_cast<long long>(p->at("state").front()));
  const auto alarms = static_cast<long long>(p->at("alarm_word").front());
  out.alarms = alarms == 0 ? "" : label_text(**map.get("alarm_word"), alarms);
  out.heater_on = *heater;
  out.sample.at = SteadyClock::now();
  out.sample.quality = Quality::good;
  return out;
}

}  // namespace hullform::drivers
