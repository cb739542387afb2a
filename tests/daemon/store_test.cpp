#include "hullform/daemon/store.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>

#include "hullform/testing/process.hpp"

namespace hullform::daemon {
namespace {

namespace fs = std::filesystem;

class StoreTest : public ::testing::Test {
 protected:
  Store open() {
    auto store = Store::open(dir_);
    EXPECT_TRUE(store) << store.error().message;
    return std::move(*store);
  }

  hullform::testing::TestDir dir_{"hullform-store"};
};

// What SQLite itself says of the file, through a connection of its own.
std::string pragma(const fs::path& file, const char* name) {
  sqlite3* db = nullptr;
  sqlite3_open_v2(file.c_str(), &db, SQLITE_OPEN_READONLY, nullptr);
  sqlite3_stmt* stmt = nullptr;
  sqlite3_prepare_v2(db, (std::string("PRAGMA ") + name).c_str(), -1, &stmt, nullptr);
  std::string value;
  if (sqlite3_step(stmt) == SQLITE_ROW) {
    value = reinterpret_cast<const char*>(sqlite3_column_text(stmt, 0));
  }
  sqlite3_finalize(stmt);
  sqlite3_close_v2(db);
  return value;
}

// A count read through a connection of its own (WAL lets it read beside a writer).
long count_rows(const fs::path& file, const char* sql) {
  if (!fs::exists(file)) return 0;
  sqlite3* db = nullptr;
  long count = 0;
  if (sqlite3_open_v2(file.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK) {
    sqlite3_busy_timeout(db, 1000);
    sqlite3_stmt* stmt = nullptr;
    if (sqlite3_prepare_v2(db, sql, -1, &stmt, nullptr) == SQLITE_OK &&
        sqlite3_step(stmt) == SQLITE_ROW) {
      count = sqlite3_column_int64(stmt, 0);
    }
    sqlite3_finalize(stmt);
  }
  sqlite3_close_v2(db);
  return count;
}

TEST_F(StoreTest, CreatesItsFileInWriteAheadLogModeAndKeepsWhatItStored) {
  std::int64_t cycle_id = 0;
  {
    Store store = open();
    auto begun = store.begin_cycle("P-17", "designs/bow.igs", 25.0, 1000.0);
    ASSERT_TRUE(begun) << begun.error().message;
    cycle_id = *begun;
    ASSERT_TRUE(store.record_iteration({cycle_id, 1, 41.5, 12.25, 1100.0}));
    ASSERT_TRUE(store.record_iteration({cycle_id, 2, 9.5, 2.75, 1200.0}));
  }
  EXPECT_EQ(pragma(dir_ / "hullform.db", "journal_mode"), "wal");
  Store reopened = open();
  auto cycle = reopened.cycle(cycle_id);
  ASSERT_TRUE(cycle && cycle->has_value());
  EXPECT_EQ((*cycle)->plate_id, "P-17");
  EXPECT_EQ((*cycle)->design, "designs/bow.igs");
  EXPECT_DOUBLE_EQ((*cycle)->thickness_mm, 25.0);
  auto iterations = reopened.iterations(cycle_id);
  ASSERT_TRUE(iterations);
  ASSERT_EQ(iterations->size(), 2u);
  EXPECT_DOUBLE_EQ((*iterations)[1].max_mm, 9.5);
  EXPECT_DOUBLE_EQ((*iterations)[1].rms_mm, 2.75);
}

TEST_F(StoreTest, APassMovesPlannedCommandedRunningDoneWithAnEventForEachMove) {
  Store store = open();
  const auto cycle_id = store.begin_cycle("P-1", "d.yaml", 20.0, 0.0).value();
  const auto job_id = store.next_job_id().value();
  ASSERT_TRUE(store.plan_job(cycle_id, 1, job_id, 3, 1.0));
  ASSERT_TRUE(store.mark_commanded(job_id, 1, 42, 2.0));
  ASSERT_TRUE(store.mark_running(job_id, 1, 0.25, 3.0));
  ASSERT_TRUE(store.mark_running(job_id, 1, 0.75, 4.0));
  ASSERT_TRUE(store.mark_done(job_id, 1, 5.0));

  const auto passes = store.passes(job_id).value();
  ASSERT_EQ(passes.size(), 3u);
  EXPECT_EQ(passes[0].status, PassStatus::Planned);
  EXPECT_EQ(passes[1].status, PassStatus::Done);
  EXPECT_EQ(passes[1].command_seq, 42);
  EXPECT_DOUBLE_EQ(passes[1].fraction_done, 1.0);
  EXPECT_EQ(passes[2].status, PassStatus::Planned);

  std::vector<std::string> kinds;
  const auto events = store.events(100).value();
  for (const auto& event : events) kinds.push_back(event.kind);
  const std::vector<std::string> expected = {"cycle_started", "job_planned",  "pass_commanded",
                                             "pass_running",  "pass_running", "pass_done"};
  EXPECT_EQ(kinds, expected);
}

TEST_F(StoreTest, AMoveThePassesStateForbidsIsRefusedAndChangesNothing) {
  Store store = open();
  const auto cycle_id = store.begin_cycle("P-1", "d.yaml", 20.0, 0.0).value();
  const auto job_id = store.next_job_id().value();
  ASSERT_TRUE(store.plan_job(cycle_id, 1, job_id, 2, 1.0));
  ASSERT_TRUE(store.mark_commanded(job_id, 0, 7, 2.0));
  ASSERT_TRUE(store.mark_done(job_id, 0, 3.0));
  const auto events_before = store.events(100).value().size();

  // A done pass is never commanded again: that would heat the line twice.
  auto again = store.mark_commanded(job_id, 0, 8, 4.0);
  ASSERT_FALSE(again);
  EXPECT_EQ(again.error().code, ErrorCode::WrongState);
  EXPECT_NE(again.error().message.find("pass 0 of job"), std::string::npos);
  EXPECT_NE(again.error().message.find("is done, not planned"), std::string::npos);
  // A planned pass cannot be done without having been commanded.
  EXPECT_EQ(store.mark_done(job_id, 1, 4.0).error().code, ErrorCode::WrongState);
  EXPECT_EQ(store.mark_running(job_id, 5, 0.5, 4.0).error().code, ErrorCode::NotFound);

  const auto passes = store.passes(job_id).value();
  EXPECT_EQ(passes[0].status, PassStatus::Done);
  EXPECT_EQ(passes[0].command_seq, 7);
  EXPECT_EQ(passes[1].status, PassStatus::Planned);
  EXPECT_EQ(store.events(100).value().size(), events_before);
}

TEST_F(StoreTest, CountsEachCommittedWriteOnceAndNoRefusedOne) {
  Store store = open();
  EXPECT_EQ(store.writes(), 0u);
  const auto cycle_id = store.begin_cycle("P-1", "d.yaml", 20.0, 0.0).value();
  EXPECT_EQ(store.writes(), 1u);  // the cycle and its event: one transaction
  const auto job_id = store.next_job_id().value();
  ASSERT_TRUE(store.plan_job(cycle_id, 1, job_id, 3, 1.0));
  EXPECT_EQ(store.writes(), 2u);  // three passes and an event: one transaction
  ASSERT_TRUE(store.mark_commanded(job_id, 0, 7, 2.0));
  ASSERT_TRUE(store.append_event("alarm", "{}", 2.5, cycle_id));
  ASSERT_TRUE(store.record_iteration({cycle_id, 1, 12.0, 3.0, 2.6}));
  EXPECT_EQ(store.writes(), 5u);
  EXPECT_FALSE(store.mark_done(job_id, 1, 3.0));   // refused: planned, not commanded
  EXPECT_EQ(store.cycles(10).value().size(), 1u);  // reads write nothing
  EXPECT_EQ(store.writes(), 5u);
  ASSERT_TRUE(store.end_cycle(cycle_id, "within tolerance", 4.0));
  EXPECT_EQ(store.writes(), 6u);
}

TEST_F(StoreTest, UnsettledPassesAreTheOnesThatMayHaveHeated) {
  Store store = open();
  const auto cycle_id = store.begin_cycle("P-1", "d.yaml", 20.0, 0.0).value();
  const auto job_id = store.next_job_id().value();
  ASSERT_TRUE(store.plan_job(cycle_id, 1, job_id, 4, 1.0));
  ASSERT_TRUE(store.mark_commanded(job_id, 0, 1, 2.0));
  ASSERT_TRUE(store.mark_done(job_id, 0, 3.0));
  ASSERT_TRUE(store.mark_commanded(job_id, 1, 2, 4.0));
  ASSERT_TRUE(store.mark_running(job_id, 1, 0.4, 5.0));
  ASSERT_TRUE(store.mark_commanded(job_id, 2, 3, 6.0));
  const auto unsettled = store.unsettled_passes().value();
  ASSERT_EQ(unsettled.size(), 2u);
  EXPECT_EQ(unsettled[0].pass_index, 1);
  EXPECT_EQ(unsettled[0].status, PassStatus::Running);
  EXPECT_DOUBLE_EQ(unsettled[0].fraction_done, 0.4);
  EXPECT_EQ(unsettled[1].pass_index, 2);
  EXPECT_EQ(unsettled[1].status, PassStatus::Commanded);

  ASSERT_TRUE(store.mark_interrupted(job_id, 1, 0.4, "daemon restarted mid-pass", 7.0));
  ASSERT_TRUE(store.mark_skipped(job_id, 1, "operator: rescan", 8.0));
  EXPECT_EQ(store.passes(job_id).value()[1].reason, "operator: rescan");
  EXPECT_EQ(store.unsettled_passes().value().size(), 1u);
}

TEST_F(StoreTest, JobIdsNeverRepeatAcrossRestarts) {
  std::uint32_t first = 0;
  {
    Store store = open();
    const auto cycle_id = store.begin_cycle("P-1", "d.yaml", 20.0, 0.0).value();
    first = store.next_job_id().value();
    ASSERT_TRUE(store.plan_job(cycle_id, 1, first, 2, 1.0));
  }
  Store store = open();
  EXPECT_GT(store.next_job_id().value(), first);
}

TEST_F(StoreTest, ACycleEndsOnceWithItsReason) {
  Store store = open();
  EXPECT_FALSE(store.open_cycle().value().has_value());
  const auto cycle_id = store.begin_cycle("P-2", "d.yaml", 20.0, 10.0).value();
  ASSERT_TRUE(store.open_cycle().value().has_value());
  EXPECT_EQ(store.open_cycle().value()->id, cycle_id);
  ASSERT_TRUE(store.end_cycle(cycle_id, "within tolerance", 20.0));
  EXPECT_FALSE(store.open_cycle().value().has_value());
  EXPECT_EQ(store.end_cycle(cycle_id, "again", 30.0).error().code, ErrorCode::WrongState);
  const auto cycle = store.cycle(cycle_id).value();
  EXPECT_EQ(cycle->stop_reason, "within tolerance");
  EXPECT_DOUBLE_EQ(cycle->ended_unix_s.value(), 20.0);
}

TEST_F(StoreTest, AFileThatIsNotAStoreIsRefusedAndLeftAsItWas) {
  fs::create_directories(dir_);
  const std::string text = "plate notes, not a database\n";
  std::ofstream(dir_ / "hullform.db") << text;
  auto store = Store::open(dir_);
  ASSERT_FALSE(store);
  EXPECT_EQ(store.error().code, ErrorCode::IoError);
  EXPECT_NE(store.error().message.find("hullform.db"), std::string::npos);
  std::ifstream in(dir_ / "hullform.db");
  std::stringstream kept;
  kept << in.rdbuf();
  EXPECT_EQ(kept.str(), text);
}

TEST_F(StoreTest, NamesFromOutsideAreStoredWhateverTheirBytes) {
  Store store = open();
  const std::string odd = "P\xff\"\n-3";
  auto cycle_id = store.begin_cycle(odd, "d.yaml", 20.0, 0.0);
  ASSERT_TRUE(cycle_id) << cycle_id.error().message;
  EXPECT_EQ(store.cycle(*cycle_id).value()->plate_id, odd);
}

// A writer killed at a random moment leaves every pass with the event of its last move: a
// pass's status and the event log never disagree, whatever the kill interrupted.
TEST_F(StoreTest, AKillNineMidWritingLeavesPassesAndEventsInAgreement) {
  fs::create_directories(dir_);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    auto store = Store::open(dir_);
    if (!store) ::_exit(2);
    const auto cycle_id = store->begin_cycle("P-9", "d.yaml", 20.0, 0.0).value();
    for (int round = 0;; ++round) {
      const auto job_id = store->next_job_id().value();
      if (!store->plan_job(cycle_id, round, job_id, 8, 0.0)) ::_exit(3);
      for (int pass = 0; pass < 8; ++pass) {
        if (!store->mark_commanded(job_id, pass, 1, 0.0)) ::_exit(4);
        if (!store->mark_running(job_id, pass, 0.5, 0.0)) ::_exit(5);
        if (!store->mark_done(job_id, pass, 0.0)) ::_exit(6);
      }
    }
  }
  // Let the child commit a few hundred moves, then kill it without warning.
  for (int i = 0;
       i < 1000 && count_rows(dir_ / "hullform.db",
                              "SELECT COUNT(*) FROM events WHERE kind = 'pass_done'") < 100;
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(::kill(child, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the writer stopped on its own: exit " << WEXITSTATUS(status);

  Store store = open();
  std::map<std::pair<std::uint32_t, int>, std::string> last_event;
  const auto events = store.events(1'000'000).value();
  for (const auto& event : events) {
    if (event.kind.rfind("pass_", 0) != 0) continue;
    const auto detail = nlohmann::json::parse(event.detail);
    last_event[{detail.at("job_id").get<std::uint32_t>(), detail.at("pass").get<int>()}] =
        event.kind.substr(5);
  }
  ASSERT_FALSE(last_event.empty());
  int checked = 0;
  for (std::uint32_t job = 1; job < store.next_job_id().value(); ++job) {
    const auto passes = store.passes(job).value();
    for (const auto& pass : passes) {
      const auto found = last_event.find({job, pass.pass_index});
      if (pass.status == PassStatus::Planned) {
        EXPECT_EQ(found, last_event.end()) << "job " << job << " pass " << pass.pass_index;
      } else {
        ASSERT_NE(found, last_event.end()) << "job " << job << " pass " << pass.pass_index;
        EXPECT_EQ(found->second, name(pass.status)) << "job " << job << " pass " << pass.pass_index;
      }
      ++checked;
    }
  }
  EXPECT_GT(checked, 8);
}

}  // namespace
}  // namespace hullform::daemon
