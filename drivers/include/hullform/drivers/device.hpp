#pragma once
/// \file
/// The devices over a link: the gantry/scanner and the heating head, every address, type,
/// scale and code taken from the device's register map (config/registers/*.yaml). The
/// operations are jobs for the device's Link: they run on the link thread with its Session
/// and are submitted with Link::submit (or run_job).
///
/// Commands follow the maps' handshake: the arguments, `command` and `command_seq` in one
/// write, `command_seq` last; the device acts once per new sequence number and echoes it in
/// `command_ack_seq` with `command_result` / `command_reason`. Nothing is ever resent by the
/// driver on its own: after a dropped link the caller decides, and resend() reads
/// `command_ack_seq` first, so a command the device already took does not run twice.

#include <array>
#include <chrono>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "hullform/drivers/link.hpp"
#include "hullform/drivers/register_map.hpp"

namespace hullform::drivers {

/// One register's decoded value with its quality (for `hullform device read`).
struct RegisterValue {
  const Register* reg = nullptr;
  std::vector<double> numbers;  ///< numeric types and bools (0/1)
  std::string text;             ///< ascii, and the label of a code or bit word
  Sample<bool> sample;          ///< time and quality (the value is unused)
  std::string error;            ///< why the quality is bad
};

/// Map-aware access to one unit over a Session (link thread only).
class DeviceIo {
 public:
  DeviceIo(Session& session, const RegisterMap& map, int unit)
      : session_(session), map_(map), unit_(unit) {}

  [[nodiscard]] Result<std::vector<double>> numbers(std::string_view name);
  [[nodiscard]] Result<double> number(std::string_view name);
  [[nodiscard]] Result<bool> bit(std::string_view name);
  /// Several numeric entries of one table read in as few requests as their span allows.
  [[nodiscard]] Result<std::map<std::string, std::vector<double>>> numbers_of(
      const std::vector<std::string_view>& names);
  /// Writes entries of the holding table; consecutive entries go in one request per block.
  [[nodiscard]] Result<void> write(std::string_view name, std::span<const double> values);
  /// Every entry of the map, decoded, each with its quality.
  [[nodiscard]] std::vector<RegisterValue> read_all();

  [[nodiscard]] Session& session() { return session_; }
  [[nodiscard]] const RegisterMap& map() const { return map_; }
  [[nodiscard]] int unit() const { return unit_; }
  /// "ENDPOINT unit N (DEVICE)", for messages.
  [[nodiscard]] std::string where() const;

 private:
  Session& session_;
  const RegisterMap& map_;
  int unit_;
};

/// The code of a labelled value: the label of `reg` whose text starts with the word(s)
/// `text` ("home" in "Codes: ...; 2 = home; ..."). InvalidConfig naming the map otherwise.
[[nodiscard]] Result<int> code_of(const RegisterMap& map, std::string_view reg_name,
                                  std::string_view text);

/// A command as sent: what it was and its sequence number.
struct Command {
  std::string name;  ///< its label in the map ("start")
  int code = 0;
  std::uint16_t seq = 0;
  std::map<std::string, std::vector<double>> arguments;
};

/// How a command ended: done, or refused/failed with the map's reason text.
struct CommandOutcome {
  std::uint16_t seq = 0;
  std::string result;   ///< label of command_result: done, busy, refused, failed
  std::string reason;   ///< label of command_reason when refused or failed
  bool written = true;  ///< false when resend() found the device had already taken it
};

/// Sends a command (arguments, command and command_seq in one write) with a fresh sequence
/// number, after the device's current command_ack_seq. Returns the command as sent.
[[nodiscard]] Result<Command> send_command(DeviceIo& io, std::string_view name,
                                           std::map<std::string, std::vector<double>> arguments);
/// Sends `command` again only when command_ack_seq does not show its sequence number.
[[nodiscard]] Result<CommandOutcome> resend(DeviceIo& io, const Command& command);
/// Waits until command_ack_seq shows `seq` and the result is no longer busy (polling every
/// `poll`; transient link failures are waited out until `timeout`). A refused or failed
/// command is DeviceFault with the map's reason text.
[[nodiscard]] Result<CommandOutcome> wait_command(
    DeviceIo& io, std::uint16_t seq, std::chrono::milliseconds timeout,
    std::chrono::milliseconds poll = std::chrono::milliseconds(20));
/// send_command then wait_command.
[[nodiscard]] Result<CommandOutcome> run_command(
    DeviceIo& io, std::string_view name, std::map<std::string, std::vector<double>> arguments,
    std::chrono::milliseconds timeout);

// === Gantry / scanner

struct ScanArea {
  double x0_mm = 0, y0_mm = 0, x1_mm = 0, y1_mm = 0;
  double line_spacing_mm = 10;
  double point_spacing_mm = 10;
};

struct ScanResult {
  std::vector<std::array<double, 3>> points_mm;  ///< cell frame, profile by profile
  std::vector<int> profile;                      ///< profile index of each point
  int profiles = 0;
  int pages = 0;
  int pages_reread = 0;  ///< pages read again after a failed read, a stale echo or a bad CRC
  std::uint32_t crc32 = 0;
};

/// Gantry operations (jobs on the gantry's link).
[[nodiscard]] Result<CommandOutcome> gantry_home(DeviceIo& io, std::chrono::milliseconds timeout);
[[nodiscard]] Result<CommandOutcome> gantry_move(DeviceIo& io, double x_mm, double y_mm,
                                                 double speed_mm_s,
                                                 std::chrono::milliseconds timeout);
/// Scans the area and collects its points (scan_collect).
[[nodiscard]] Result<ScanResult> gantry_scan(DeviceIo& io, const ScanArea& area,
                                             std::chrono::milliseconds timeout);
/// Reads the last complete scan out of the paged buffer: each page checked (echo, count,
/// CRC-32) and only a page that fails read again (up to `page_attempts` times); at the end
/// the point count and the whole scan's CRC-32.
[[nodiscard]] Result<ScanResult> gantry_collect(DeviceIo& io, int page_attempts = 5);

// === Heating head

struct HeadPass {
  int index = 0;
  int side = 0;  ///< code of pass_side in the map (0 top, 1 bottom in the shipped map)
  double power_kw = 0;
  std::vector<std::array<double, 3>> path_mm;  ///< cell frame
  std::vector<double> speed_mm_s;              ///< one per segment
};

struct HeadJob {
  std::uint32_t job_id = 1;
  std::vector<HeadPass> passes;
};

/// The CRC-32 records of the map's header, computed from the encoded registers.
[[nodiscard]] Result<std::uint32_t> pass_crc32(const RegisterMap& map, const HeadPass& pass);
[[nodiscard]] Result<std::uint32_t> job_crc32(const RegisterMap& map, const HeadJob& job);

/// Uploads the job pass by pass (a pass whose echoed CRC-32 differs is stored again), reads
/// back the stored job id, pass count and CRC-32, then verifies it (command verify).
[[nodiscard]] Result<void> head_upload(DeviceIo& io, const HeadJob& job,
                                       std::chrono::milliseconds timeout);
/// Starts passes [start_pass, start_pass + count) (count 0: to the end) with a fresh sequence
/// number; returns the command as sent (for resend()).
[[nodiscard]] Result<Command> head_start(DeviceIo& io, int start_pass, int count);
[[nodiscard]] Result<CommandOutcome> head_abort(DeviceIo& io, std::chrono::milliseconds timeout);

struct HeadProgress {
  std::uint32_t job_id = 0;
  int pass = 0;
  double fraction = 0;
  int passes_done = 0;
  int last_done_pass = -1;  ///< -1: none
  std::string state;        ///< the map's label of `state`
  bool heater_on = false;
  std::string alarms;  ///< the map's labels of alarm_word's set bits, "" when none
  Sample<bool> sample;
};
[[nodiscard]] Result<HeadProgress> head_progress(DeviceIo& io);

}  // namespace hullform::drivers

namespace hullform::drivers {

/// Has `link` write the map's host_heartbeat of `unit` every `period` from its own thread.
[[nodiscard]] Result<void> attach_heartbeat(Link& link, const RegisterMap& map, int unit,
                                            std::chrono::milliseconds period);

}  // namespace hullform::drivers
