#pragma once
/// \file
/// The daemon's durable record: plates, cycles, iterations, heating passes and events in one
/// SQLite file (WAL, synchronous=FULL, so that a commit survives a power loss). A pass is
/// journalled before it is commanded and moves Planned -> Commanded -> Running -> Done, or to
/// Interrupted; every move is one transaction together with its event, so after a crash the
/// store shows exactly which passes may have heated. Not thread-safe: one writer (the daemon's
/// control loop) owns it.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hullform/core/result.hpp"

struct sqlite3;

namespace hullform::daemon {

enum class PassStatus : std::uint8_t {
  Planned,      ///< in a job, not yet commanded
  Commanded,    ///< the start command is about to go or went to the head
  Running,      ///< the head reports it heating
  Done,         ///< the head reported it complete
  Interrupted,  ///< stopped part-way, or unknown after a crash: never reheated automatically
  Skipped,      ///< an operator or a rescan decided not to run it
};

[[nodiscard]] std::string_view name(PassStatus status);

struct PassRecord {
  std::int64_t cycle_id = 0;
  int iteration = 0;
  std::uint32_t job_id = 0;
  int pass_index = 0;
  PassStatus status = PassStatus::Planned;
  std::uint16_t command_seq = 0;  ///< the head's command sequence number it was started with
  double fraction_done = 0.0;     ///< the last fraction the head confirmed
  std::string reason;             ///< why it was interrupted or skipped
};

struct CycleRecord {
  std::int64_t id = 0;
  std::string plate_id;
  std::string design;
  double thickness_mm = 0.0;
  double started_unix_s = 0.0;
  std::optional<double> ended_unix_s;
  std::string stop_reason;  ///< empty while the cycle is open
};

struct IterationRecord {
  std::int64_t cycle_id = 0;
  int number = 0;
  double max_mm = 0.0;
  double rms_mm = 0.0;
  double recorded_unix_s = 0.0;
};

struct EventRecord {
  std::int64_t id = 0;
  double unix_s = 0.0;
  std::optional<std::int64_t> cycle_id;
  std::string kind;
  std::string detail;  ///< JSON text
};

class Store {
 public:
  /// Opens (creating when needed) `dir/hullform.db`. IoError naming the file when it cannot be
  /// opened, is not a hullform store, or fails its integrity check.
  [[nodiscard]] static Result<Store> open(const std::filesystem::path& dir);

  Store(Store&&) noexcept;
  Store& operator=(Store&&) noexcept;
  ~Store();

  [[nodiscard]] const std::filesystem::path& file() const { return file_; }
  /// Write transactions committed since the store was opened (each one synced to disk).
  [[nodiscard]] std::uint64_t writes() const { return writes_; }

  // --- cycles and iterations

  [[nodiscard]] Result<std::int64_t> begin_cycle(std::string_view plate_id, std::string_view design,
                                                 double thickness_mm, double now_unix_s);
  /// Closes the cycle with its stop reason. WrongState when it is already closed.
  [[nodiscard]] Result<void> end_cycle(std::int64_t cycle_id, std::string_view stop_reason,
                                       double now_unix_s);
  [[nodiscard]] Result<std::optional<CycleRecord>> cycle(std::int64_t cycle_id) const;
  /// The cycle that has begun and not ended (the one a crash interrupted), if any.
  [[nodiscard]] Result<std::optional<CycleRecord>> open_cycle() const;
  /// Every cycle, newest first, at most `limit`.
  [[nodiscard]] Result<std::vector<CycleRecord>> cycles(int limit) const;

  [[nodiscard]] Result<void> record_iteration(const IterationRecord& iteration);
  [[nodiscard]] Result<std::vector<IterationRecord>> iterations(std::int64_t cycle_id) const;

  // --- heating passes

  /// A job id never used before in this store (the head sees it; it must not repeat across
  /// restarts, or a head's "last pass done" could be read as another job's).
  [[nodiscard]] Result<std::uint32_t> next_job_id() const;
  /// Journals a job's passes as Planned.
  [[nodiscard]] Result<void> plan_job(std::int64_t cycle_id, int iteration, std::uint32_t job_id,
                                      int pass_count, double now_unix_s);
  /// Planned -> Commanded, before the start command is written to the head.
  [[nodiscard]] Result<void> mark_commanded(std::uint32_t job_id, int pass_index,
                                            std::uint16_t command_seq, double now_unix_s);
  /// Commanded -> Running, from the head's own progress.
  [[nodiscard]] Result<void> mark_running(std::uint32_t job_id, int pass_index,
                                          double fraction_done, double now_unix_s);
  /// Commanded or Running -> Done, from the head's own progress.
  [[nodiscard]] Result<void> mark_done(std::uint32_t job_id, int pass_index, double now_unix_s);
  /// Commanded or Running -> Interrupted.
  [[nodiscard]] Result<void> mark_interrupted(std::uint32_t job_id, int pass_index,
                                              double fraction_done, std::string_view reason,
                                              double now_unix_s);
  /// Planned or Interrupted -> Skipped (an operator's or a rescan's decision).
  [[nodiscard]] Result<void> mark_skipped(std::uint32_t job_id, int pass_index,
                                          std::string_view reason, double now_unix_s);
  [[nodiscard]] Result<std::vector<PassRecord>> passes(std::uint32_t job_id) const;
  /// Passes that may have heated without the store knowing how far: Commanded or Running.
  [[nodiscard]] Result<std::vector<PassRecord>> unsettled_passes() const;

  // --- events

  [[nodiscard]] Result<void> append_event(std::string_view kind, std::string_view detail_json,
                                          double now_unix_s,
                                          std::optional<std::int64_t> cycle_id = std::nullopt);
  /// The newest events, oldest first, at most `limit`.
  [[nodiscard]] Result<std::vector<EventRecord>> events(int limit) const;

 private:
  Store(sqlite3* db, std::filesystem::path file);
  [[nodiscard]] Result<void> move_pass(std::uint32_t job_id, int pass_index,
                                       std::initializer_list<PassStatus> from, PassStatus to,
                                       double fraction_done, std::string_view reason,
                                       std::optional<std::uint16_t> command_seq, double now_unix_s);

  struct Closer {
    void operator()(sqlite3* db) const;
  };
  std::unique_ptr<sqlite3, Closer> db_;
  std::filesystem::path file_;
  std::uint64_t writes_ = 0;
};

}  // namespace hullform::daemon
