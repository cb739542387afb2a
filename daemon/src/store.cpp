#include "hullform/daemon/store.hpp"

#include <sqlite3.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <system_error>
#include <utility>

namespace hullform::daemon {
namespace {

constexpr int kSchemaVersion = 1;

// Status names as stored: the column is text so that `sqlite3 hullform.db` reads plainly.
constexpr std::string_view kStatusNames[] = {"planned", "commanded",   "running",
                                             "done",    "interrupted", "skipped"};

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS cycles (
  id INTEGER PRIMARY KEY,
  plate_id TEXT NOT NULL,
  design TEXT NOT NULL,
  thickness_mm REAL NOT NULL,
  started_unix_s REAL NOT NULL,
  ended_unix_s REAL,
  stop_reason TEXT NOT NULL DEFAULT '');
CREATE TABLE IF NOT EXISTS iterations (
  cycle_id INTEGER NOT NULL REFERENCES cycles(id),
  number INTEGER NOT NULL,
  max_mm REAL NOT NULL,
  rms_mm REAL NOT NULL,
  recorded_unix_s REAL NOT NULL,
  PRIMARY KEY (cycle_id, number));
CREATE TABLE IF NOT EXISTS passes (
  cycle_id INTEGER NOT NULL REFERENCES cycles(id),
  iteration INTEGER NOT NULL,
  job_id INTEGER NOT NULL,
  pass_index INTEGER NOT NULL,
  status TEXT NOT NULL CHECK (status IN
    ('planned', 'commanded', 'running', 'done', 'interrupted', 'skipped')),
  command_seq INTEGER NOT NULL DEFAULT 0,
  fraction_done REAL NOT NULL DEFAULT 0,
  reason TEXT NOT NULL DEFAULT '',
  updated_unix_s REAL NOT NULL,
  PRIMARY KEY (job_id, pass_index));
CREATE TABLE IF NOT EXISTS events (
  id INTEGER PRIMARY KEY,
  unix_s REAL NOT NULL,
  cycle_id INTEGER,
  kind TEXT NOT NULL,
  detail TEXT NOT NULL DEFAULT '{}');
)sql";

Error sqlite_error(const std::filesystem::path& file, sqlite3* db, std::string_view what) {
  return Error{ErrorCode::IoError, file.string() + ": " + std::string(what) + ": " +
                                       (db != nullptr ? sqlite3_errmsg(db) : "out of memory")};
}

/// One prepared statement, finalized on scope exit.
class Statement {
 public:
  Statement(sqlite3* db, std::string_view sql) {
    code_ = sqlite3_prepare_v2(db, sql.data(), static_cast<int>(sql.size()), &stmt_, nullptr);
  }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  ~Statement() { sqlite3_finalize(stmt_); }

  [[nodiscard]] bool prepared() const { return code_ == SQLITE_OK; }

  Statement& bind(int index, std::int64_t value) {
    keep(sqlite3_bind_int64(stmt_, index, value));
    return *this;
  }
  Statement& bind(int index, double value) {
    keep(sqlite3_bind_double(stmt_, index, value));
    return *this;
  }
  Statement& bind(int index, std::string_view value) {
    keep(sqlite3_bind_text(stmt_, index, value.data(), static_cast<int>(value.size()),
                           SQLITE_TRANSIENT));
    return *this;
  }
  Statement& bind_null(int index) {
    keep(sqlite3_bind_null(stmt_, index));
    return *this;
  }

  /// SQLITE_ROW, SQLITE_DONE or an error code.
  int step() {
    if (code_ != SQLITE_OK) return code_;
    return sqlite3_step(stmt_);
  }

  [[nodiscard]] std::int64_t integer(int column) const {
    return sqlite3_column_int64(stmt_, column);
  }
  [[nodiscard]] double real(int column) const { return sqlite3_column_double(stmt_, column); }
  [[nodiscard]] bool is_null(int column) const {
    return sqlite3_column_type(stmt_, column) == SQLITE_NULL;
  }
  [[nodiscard]] std::string text(int column) const {
    const auto* bytes = sqlite3_column_text(stmt_, column);
    if (bytes == nullptr) return {};
    return std::string(reinterpret_cast<const char*>(bytes),
                       static_cast<std::size_t>(sqlite3_column_bytes(stmt_, column)));
  }

 private:
  void keep(int code) {
    if (code_ == SQLITE_OK) code_ = code;
  }

  sqlite3_stmt* stmt_ = nullptr;
  int code_ = SQLITE_OK;
};

Result<void> exec(sqlite3* db, const std::filesystem::path& file, const char* sql) {
  char* message = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &message) != SQLITE_OK) {
    std::string text = message != nullptr ? message : sqlite3_errmsg(db);
    sqlite3_free(message);
    return make_error(ErrorCode::IoError, file.string() + ": " + text);
  }
  return {};
}

/// BEGIN IMMEDIATE ... COMMIT, rolled back unless committed.
class Transaction {
 public:
  Transaction(sqlite3* db, const std::filesystem::path& file, std::uint64_t& writes)
      : db_(db), file_(file), writes_(writes) {}
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  ~Transaction() {
    if (open_) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
  }
  Result<void> begin() {
    auto begun = exec(db_, file_, "BEGIN IMMEDIATE");
    open_ = begun.has_value();
    return begun;
  }
  Result<void> commit() {
    auto committed = exec(db_, file_, "COMMIT");
    if (committed) {
      open_ = false;
      ++writes_;
    }
    return committed;
  }

 private:
  sqlite3* db_;
  const std::filesystem::path& file_;
  std::uint64_t& writes_;
  bool open_ = false;
};

std::optional<PassStatus> parse_status(std::string_view text) {
  for (std::size_t i = 0; i < std::size(kStatusNames); ++i) {
    if (kStatusNames[i] == text) return static_cast<PassStatus>(i);
  }
  return std::nullopt;
}

// Names from outside (a plate id from the PLC) may be any bytes: never throw on them.
std::string to_text(const nlohmann::json& detail) {
  return detail.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::string pass_event_detail(std::uint32_t job_id, int pass_index, double fraction_done,
                              std::string_view reason) {
  nlohmann::json detail = {{"job_id", job_id}, {"pass", pass_index}, {"fraction", fraction_done}};
  if (!reason.empty()) detail["reason"] = reason;
  return to_text(detail);
}

constexpr const char* kPassColumns =
    "SELECT cycle_id, iteration, job_id, pass_index, status, command_seq, fraction_done, reason "
    "FROM passes ";

PassRecord read_pass(const Statement& row) {
  PassRecord pass;
  pass.cycle_id = row.integer(0);
  pass.iteration = static_cast<int>(row.integer(1));
  pass.job_id = static_cast<std::uint32_t>(row.integer(2));
  pass.pass_index = static_cast<int>(row.integer(3));
  pass.status = parse_status(row.text(4)).value_or(PassStatus::Interrupted);
  pass.command_seq = static_cast<std::uint16_t>(row.integer(5));
  pass.fraction_done = row.real(6);
  pass.reason = row.text(7);
  return pass;
}

constexpr const char* kCycleColumns =
    "SELECT id, plate_id, design, thickness_mm, started_unix_s, ended_unix_s, stop_reason "
    "FROM cycles ";

CycleRecord read_cycle(const Statement& row) {
  CycleRecord cycle;
  cycle.id = row.integer(0);
  cycle.plate_id = row.text(1);
  cycle.design = row.text(2);
  cycle.thickness_mm = row.real(3);
  cycle.started_unix_s = row.real(4);
  if (!row.is_null(5)) cycle.ended_unix_s = row.real(5);
  cycle.stop_reason = row.text(6);
  return cycle;
}

std::string status_list(std::initializer_list<PassStatus> statuses) {
  std::string out;
  std::size_t i = 0;
  for (const PassStatus status : statuses) {
    if (i > 0) out += (i + 1 == statuses.size()) ? " or " : ", ";
    out += name(status);
    ++i;
  }
  return out;
}

Result<void> check_schema(sqlite3* db, const std::filesystem::path& file) {
  Statement version(db, "SELECT value FROM meta WHERE key = 'schema_version'");
  const int code = version.step();
  if (code == SQLITE_DONE) {
    Statement insert(db, "INSERT INTO meta (key, value) VALUES ('schema_version', ?1)");
    insert.bind(1, std::to_string(kSchemaVersion));
    if (insert.step() != SQLITE_DONE) return tl::unexpected(sqlite_error(file, db, "meta"));
    return {};
  }
  if (code != SQLITE_ROW) return tl::unexpected(sqlite_error(file, db, "meta"));
  if (version.text(0) != std::to_string(kSchemaVersion)) {
    return make_error(ErrorCode::IoError, file.string() + ": store schema version " +
                                              version.text(0) + ", this hullformd reads " +
                                              std::to_string(kSchemaVersion));
  }
  return {};
}

}  // namespace

std::string_view name(PassStatus status) { return kStatusNames[static_cast<int>(status)]; }

void Store::Closer::operator()(sqlite3* db) const { sqlite3_close_v2(db); }

Store::Store(sqlite3* db, std::filesystem::path file) : db_(db), file_(std::move(file)) {}
Store::Store(Store&&) noexcept = default;
Store& Store::operator=(Store&&) noexcept = default;
Store::~Store() = default;

Result<Store> Store::open(const std::filesystem::path& dir) {
  std::error_code error;
  std::filesystem::create_directories(dir, error);
  if (error) {
    return make_error(ErrorCode::IoError,
                      dir.string() + ": cannot create the store directory: " + error.message());
  }
  const auto file = dir / "hullform.db";
  sqlite3* raw = nullptr;
  const int opened =
      sqlite3_open_v2(file.c_str(), &raw, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr);
  Store store(raw, file);
  if (opened != SQLITE_OK) return tl::unexpected(sqlite_error(file, raw, "cannot open"));
  sqlite3_busy_timeout(raw, 2000);
  // A store that is not SQLite at all fails here, on the first read.
  if (auto wal = exec(raw, file, "PRAGMA journal_mode=WAL"); !wal) {
    return make_error(ErrorCode::IoError, wal.error().message + " (is it a hullform store?)");
  }
  // FULL: the WAL is synced on every commit, so a pass marked Commanded survives a power loss.
  if (auto full = exec(raw, file, "PRAGMA synchronous=FULL; PRAGMA foreign_keys=ON"); !full) {
    return tl::unexpected(full.error());
  }
  {
    Statement check(raw, "PRAGMA quick_check");
    if (check.step() != SQLITE_ROW || check.text(0) != "ok") {
      return make_error(ErrorCode::IoError,
                        file.string() + ": failed its integrity check: " + check.text(0));
    }
  }
  if (auto schema = exec(raw, file, kSchema); !schema) return tl::unexpected(schema.error());
  if (auto version = check_schema(raw, file); !version) return tl::unexpected(version.error());
  return store;
}

Result<std::int64_t> Store::begin_cycle(std::string_view plate_id, std::string_view design,
                                        double thickness_mm, double now_unix_s) {
  Transaction transaction(db_.get(), file_, writes_);
  if (auto begun = transaction.begin(); !begun) return tl::unexpected(begun.error());
  Statement insert(db_.get(),
                   "INSERT INTO cycles (plate_id, design, thickness_mm, started_unix_s) "
                   "VALUES (?1, ?2, ?3, ?4)");
  insert.bind(1, plate_id).bind(2, design).bind(3, thickness_mm).bind(4, now_unix_s);
  if (insert.step() != SQLITE_DONE) {
    return tl::unexpected(sqlite_error(file_, db_.get(), "begin cycle"));
  }
  const std::int64_t id = sqlite3_last_insert_rowid(db_.get());
  const std::string detail = to_text({{"plate_id", plate_id}, {"design", design}});
  if (auto event = append_event("cycle_started", detail, now_unix_s, id); !event) {
    return tl::unexpected(event.error());
  }
  if (auto committed = transaction.commit(); !committed) {
    return tl::unexpected(committed.error());
  }
  return id;
}

Result<void> Store::end_cycle(std::int64_t cycle_id, std::string_view stop_reason,
                              double now_unix_s) {
  Transaction transaction(db_.get(), file_, writes_);
  if (auto begun = transaction.begin(); !begun) return begun;
  Statement update(db_.get(),
                   "UPDATE cycles SET ended_unix_s = ?2, stop_reason = ?3 "
                   "WHERE id = ?1 AND ended_unix_s IS NULL");
  update.bind(1, cycle_id).bind(2, now_unix_s).bind(3, stop_reason);
  if (update.step() != SQLITE_DONE) {
    return tl::unexpected(sqlite_error(file_, db_.get(), "end cycle"));
  }
  if (sqlite3_changes(db_.get()) == 0) {
    return make_error(ErrorCode::WrongState,
                      "cycle " + std::to_string(cycle_id) + " is not open (unknown or ended)");
  }
  const std::string detail = to_text({{"stop_reason", stop_reason}});
  if (auto event = append_event("cycle_ended", detail, now_unix_s, cycle_id); !event) {
    return event;
  }
  return transaction.commit();
}

Result<std::optional<CycleRecord>> Store::cycle(std::int64_t cycle_id) const {
  Statement query(db_.get(), std::string(kCycleColumns) + "WHERE id = ?1");
  query.bind(1, cycle_id);
  const int code = query.step();
  if (code == SQLITE_DONE) return std::optional<CycleRecord>{};
  if (code != SQLITE_ROW) return tl::unexpected(sqlite_error(file_, db_.get(), "read cycle"));
  return std::optional(read_cycle(query));
}

Result<std::optional<CycleRecord>> Store::open_cycle() const {
  Statement query(db_.get(), std::string(kCycleColumns) +
                                 "WHERE ended_unix_s IS NULL ORDER BY id DESC LIMIT 1");
  const int code = query.step();
  if (code == SQLITE_DONE) return std::optional<CycleRecord>{};
  if (code != SQLITE_ROW) return tl::unexpected(sqlite_error(file_, db_.get(), "read cycle"));
  return std::optional(read_cycle(query));
}

Result<std::vector<CycleRecord>> Store::cycles(int limit) const {
  Statement query(db_.get(), std::string(kCycleColumns) + "ORDER BY id DESC LIMIT ?1");
  query.bind(1, std::int64_t{limit});
  std::vector<CycleRecord> out;
  int code = SQLITE_ROW;
  while ((code = query.step()) == SQLITE_ROW) out.push_back(read_cycle(query));
  if (code != SQLITE_DONE) return tl::unexpected(sqlite_error(file_, db_.get(), "read cycles"));
  return out;
}

Result<void> Store::record_iteration(const IterationRecord& iteration) {
  Statement insert(db_.get(),
                   "INSERT OR REPLACE INTO iterations "
                   "(cycle_id, number, max_mm, rms_mm, recorded_unix_s) "
                   "VALUES (?1, ?2, ?3, ?4, ?5)");
  insert.bind(1, iteration.cycle_id)
      .bind(2, std::int64_t{iteration.number})
      .bind(3, iteration.max_mm)
      .bind(4, iteration.rms_mm)
      .bind(5, iteration.recorded_unix_s);
  if (insert.step() != SQLITE_DONE) {
    return tl::unexpected(sqlite_error(file_, db_.get(), "record iteration"));
  }
  if (sqlite3_get_autocommit(db_.get()) != 0) ++writes_;  // committed on its own
  return {};
}

Result<std::vector<IterationRecord>> Store::iterations(std::int64_t cycle_id) const {
  Statement query(db_.get(),
                  "SELECT cycle_id, number, max_mm, rms_mm, recorded_unix_s FROM iterations "
                  "WHERE cycle_id = ?1 ORDER BY number");
  query.bind(1, cycle_id);
  std::vector<IterationRecord> out;
  int code = SQLITE_ROW;
  while ((code = query.step()) == SQLITE_ROW) {
    out.push_back(IterationRecord{query.integer(0), static_cast<int>(query.integer(1)),
                                  query.real(2), query.real(3), query.real(4)});
  }
  if (code != SQLITE_DONE) {
    return tl::unexpected(sqlite_error(file_, db_.get(), "read iterations"));
  }
  return out;
}

Result<std::uint32_t> Store::next_job_id() const {
  Statement query(db_.get(), "SELECT COALESCE(MAX(job_id), 0) FROM passes");
  if (query.step() != SQLITE_ROW) {
    return tl::unexpected(sqlite_error(file_, db_.get(), "read job ids"));
  }
  return static_cast<std::uint32_t>(query.integer(0) + 1);
}

Result<void> Store::plan_job(std::int64_t cycle_id, int iteration, std::uint32_t job_id,
                             int pass_count, double now_unix_s) {
  Transaction transaction(db_.get(), file_, writes_);
  if (auto begun = transaction.begin(); !begun) return begun;
  for (int pass = 0; pass < pass_count; ++pass) {
    Statement insert(db_.get(),
                     "INSERT INTO passes "
                     "(cycle_id, iteration, job_id, pass_index, status, updated_unix_s) "
                     "VALUES (?1, ?2, ?3, ?4, 'planned', ?5)");
    insert.bind(1, cycle_id)
        .bind(2, std::int64_t{iteration})
        .bind(3, std::int64_t{job_id})
        .bind(4, std::int64_t{pass})
        .bind(5, now_unix_s);
    if (insert.step() != SQLITE_DONE) {
      return tl::unexpected(
          sqlite_error(file_, db_.get(),
                       "plan job " + std::to_string(job_id) + " pass " + std::to_string(pass)));
    }
  }
  const std::string detail =
      to_text({{"job_id", job_id}, {"passes", pass_count}, {"iteration", iteration}});
  if (auto event = append_event("job_planned", detail, now_unix_s, cycle_id); !event) {
    return event;
  }
  return transaction.commit();
}

Result<void> Store::move_pass(std::uint32_t job_id, int pass_index,
                              std::initializer_list<PassStatus> from, PassStatus to,
                              double fraction_done, std::string_view reason,
                              std::optional<std::uint16_t> command_seq, double now_unix_s) {
  Transaction transaction(db_.get(), file_, writes_);
  if (auto begun = transaction.begin(); !begun) return begun;
  const std::string which =
      "pass " + std::to_string(pass_index) + " of job " + std::to_string(job_id);
  Statement query(db_.get(),
                  "SELECT status, cycle_id FROM passes "
                  "WHERE job_id = ?1 AND pass_index = ?2");
  query.bind(1, std::int64_t{job_id}).bind(2, std::int64_t{pass_index});
  const int code = query.step();
  if (code == SQLITE_DONE) return make_error(ErrorCode::NotFound, which + " is not in the store");
  if (code != SQLITE_ROW) return tl::unexpected(sqlite_error(file_, db_.get(), which));
  const auto current = parse_status(query.text(0));
  const std::int64_t cycle_id = query.integer(1);
  if (!current || std::find(from.begin(), from.end(), *current) == from.end()) {
    return make_error(ErrorCode::WrongState, which + " is " + query.text(0) + ", not " +
                                                 status_list(from) + ": it cannot become " +
                                                 std::string(name(to)));
  }
  Statement update(db_.get(),
                   "UPDATE passes SET status = ?3, fraction_done = ?4, reason = ?5, "
                   "updated_unix_s = ?6, command_seq = COALESCE(?7, command_seq) "
                   "WHERE job_id = ?1 AND pass_index = ?2");
  update.bind(1, std::int64_t{job_id})
      .bind(2, std::int64_t{pass_index})
      .bind(3, name(to))
      .bind(4, fraction_done)
      .bind(5, reason)
      .bind(6, now_unix_s);
  if (command_seq) {
    update.bind(7, std::int64_t{*command_seq});
  } else {
    update.bind_null(7);
  }
  if (update.step() != SQLITE_DONE) return tl::unexpected(sqlite_error(file_, db_.get(), which));
  const std::string kind = "pass_" + std::string(name(to));
  if (auto event = append_event(kind, pass_event_detail(job_id, pass_index, fraction_done, reason),
                                now_unix_s, cycle_id);
      !event) {
    return event;
  }
  return transaction.commit();
}

Result<void> Store::mark_commanded(std::uint32_t job_id, int pass_index, std::uint16_t command_seq,
                                   double now_unix_s) {
  return move_pass(job_id, pass_index, {PassStatus::Planned}, PassStatus::Commanded, 0.0, "",
                   command_seq, now_unix_s);
}

Result<void> Store::mark_running(std::uint32_t job_id, int pass_index, double fraction_done,
                                 double now_unix_s) {
  return move_pass(job_id, pass_index, {PassStatus::Commanded, PassStatus::Running},
                   PassStatus::Running, fraction_done, "", std::nullopt, now_unix_s);
}

Result<void> Store::mark_done(std::uint32_t job_id, int pass_index, double now_unix_s) {
  return move_pass(job_id, pass_index, {PassStatus::Commanded, PassStatus::Running},
                   PassStatus::Done, 1.0, "", std::nullopt, now_unix_s);
}

Result<void> Store::mark_interrupted(std::uint32_t job_id, int pass_index, double fraction_done,
                                     std::string_view reason, double now_unix_s) {
  return move_pass(job_id, pass_index, {PassStatus::Commanded, PassStatus::Running},
                   PassStatus::Interrupted, fraction_done, reason, std::nullopt, now_unix_s);
}

Result<void> Store::mark_skipped(std::uint32_t job_id, int pass_index, std::string_view reason,
                                 double now_unix_s) {
  return move_pass(job_id, pass_index, {PassStatus::Planned, PassStatus::Interrupted},
                   PassStatus::Skipped, 0.0, reason, std::nullopt, now_unix_s);
}

Result<std::vector<PassRecord>> Store::passes(std::uint32_t job_id) const {
  Statement query(db_.get(), std::string(kPassColumns) + "WHERE job_id = ?1 ORDER BY pass_index");
  query.bind(1, std::int64_t{job_id});
  std::vector<PassRecord> out;
  int code = SQLITE_ROW;
  while ((code = query.step()) == SQLITE_ROW) out.push_back(read_pass(query));
  if (code != SQLITE_DONE) return tl::unexpected(sqlite_error(file_, db_.get(), "read passes"));
  return out;
}

Result<std::vector<PassRecord>> Store::unsettled_passes() const {
  Statement query(db_.get(), std::string(kPassColumns) +
                                 "WHERE status IN ('commanded', 'running') "
                                 "ORDER BY job_id, pass_index");
  std::vector<PassRecord> out;
  int code = SQLITE_ROW;
  while ((code = query.step()) == SQLITE_ROW) out.push_back(read_pass(query));
  if (code != SQLITE_DONE) return tl::unexpected(sqlite_error(file_, db_.get(), "read passes"));
  return out;
}

Result<void> Store::append_event(std::string_view kind, std::string_view detail_json,
                                 double now_unix_s, std::optional<std::int64_t> cycle_id) {
  Statement insert(db_.get(),
                   "INSERT INTO events (unix_s, cycle_id, kind, detail) VALUES (?1, ?2, ?3, ?4)");
  insert.bind(1, now_unix_s).bind(3, kind).bind(4, detail_json);
  if (cycle_id) {
    insert.bind(2, *cycle_id);
  } else {
    insert.bind_null(2);
  }
  if (insert.step() != SQLITE_DONE) {
    return tl::unexpected(sqlite_error(file_, db_.get(), "append event"));
  }
  // Outside a transaction the insert committed on its own; inside one, the commit counts.
  if (sqlite3_get_autocommit(db_.get()) != 0) ++writes_;
  return {};
}

Result<std::vector<EventRecord>> Store::events(int limit) const {
  Statement query(db_.get(),
                  "SELECT id, unix_s, cycle_id, kind, detail FROM "
                  "(SELECT * FROM events ORDER BY id DESC LIMIT ?1) ORDER BY id");
  query.bind(1, std::int64_t{limit});
  std::vector<EventRecord> out;
  int code = SQLITE_ROW;
  while ((code = query.step()) == SQLITE_ROW) {
    EventRecord event;
    event.id = query.integer(0);
    event.unix_s = query.real(1);
    if (!query.is_null(2)) event.cycle_id = query.integer(2);
    event.kind = query.text(3);
    event.detail = query.text(4);
    out.push_back(std::move(event));
  }
  if (code != SQLITE_DONE) return tl::unexpected(sqlite_error(file_, db_.get(), "read events"));
  return out;
}

}  // namespace hullform::daemon
