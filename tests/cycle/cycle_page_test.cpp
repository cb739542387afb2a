// The cycle's morning report (hullform/cycle_report/cycle_page.hpp), over iteration folders
// written as the cell writes them: the sample plate flat as delivered (a job planned) and then
// within tolerance.

#include "hullform/cycle_report/cycle_page.hpp"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>

#include <csignal>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "hullform/cycle/plate.hpp"
#include "hullform/cycle/step.hpp"
#include "hullform/cycle_report/iteration.hpp"
#include "hullform/geometry/sampling.hpp"
#include "two_steps.hpp"

namespace hullform::cycle_report {
namespace {

namespace fs = std::filesystem;
using cycle::test::hidden_in;
using cycle::test::text_of;
using geometry::Vec3;

std::size_t count_of(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

std::string two_decimals(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.2f", v);
  return text;
}

class CyclePage : public cycle::test::TwoStepsTest {
 protected:
  // The two iterations' folders as the cell leaves them; the rows are returned.
  std::vector<IterationRow> write_two_iterations() {
    const ArtifactNames names{"plate.yaml", "sample scan", 10.0};
    std::vector<IterationRow> rows{row_of(plate(), flat(), flat_scan().size(), 10.0),
                                   row_of(plate(), done(), design_scan().size(), 10.0)};
    rows[0].scan_min = 3.5;
    rows[1].scan_min = 3.25;
    EXPECT_TRUE(write_iteration_artifacts(dir_, plate(), flat(), flat_scan(), rows[0], names));
    EXPECT_TRUE(write_iteration_artifacts(dir_, plate(), done(), design_scan(), rows[1], names));
    return rows;
  }

  static CycleSummary summary() {
    CycleSummary s;
    s.cycle_id = 7;
    s.plate_id = "P-0042";
    s.design = "plate.yaml";
    s.stop_reason = "within tolerance";
    s.started_unix_s = 1798156800.0;  // 2026-12-25 00:00:00 UTC
    s.ended_unix_s = 1798160400.0;
    s.tolerance_max_mm = 10;
    s.tolerance_rms_mm = 3;
    s.alarms.push_back({1798157730.0, "HeadLinkLost: the head's link is down <3 polls>"});
    s.recorded = {{0, 1798156800.0 + 600}, {1, 1798156800.0 + 1500}};
    return s;
  }

  static std::size_t planned_passes() { return flat().plan->job.passes.size(); }
};

TEST_F(CyclePage, ThePageHoldsTheRowsStopReasonAlarmsAndLinks) {
  const auto rows = write_two_iterations();
  ASSERT_GT(planned_passes(), 0U);
  const auto page = write_cycle_page(dir_, summary());
  ASSERT_TRUE(page) << page.error().message;
  EXPECT_EQ(*page, dir_ / "index.html");
  const std::string html = text_of(*page);

  for (const IterationRow& row : rows) {
    EXPECT_NE(html.find("<td>" + two_decimals(row.max_mm) + "</td>"), std::string::npos)
        << "max of iteration " << row.iteration;
    EXPECT_NE(html.find("<td>" + two_decimals(row.rms_mm) + "</td>"), std::string::npos)
        << "RMS of iteration " << row.iteration;
  }
  const auto table_at = html.find("Table 1");
  ASSERT_NE(table_at, std::string::npos);
  EXPECT_LT(html.find("<tr><td>0</td>", table_at), html.find("<tr><td>1</td>", table_at));
  EXPECT_NE(html.find("within tolerance"), std::string::npos);
  EXPECT_NE(html.find("2026-12-25 00:15:30 UTC"), std::string::npos) << "the alarm's time";
  EXPECT_NE(html.find("HeadLinkLost: the head&#39;s link is down &lt;3 polls&gt;"),
            std::string::npos)
      << "the alarm's text, escaped";
  EXPECT_NE(html.find("href=\"iteration-0/index.html\""), std::string::npos);
  EXPECT_NE(html.find("href=\"iteration-1/index.html\""), std::string::npos);
  EXPECT_NE(html.find("href=\"iteration-0/job.json\""), std::string::npos);
  EXPECT_EQ(html.find("iteration-1/job.json"), std::string::npos) << "no job was planned then";
  EXPECT_EQ(count_of(html, "class=\"pass\""), planned_passes()) << "one line a pass";
  EXPECT_NE(html.find("class=\"max_mm\""), std::string::npos) << "the plot's max line";
  EXPECT_EQ(count_of(html, "class=\"tolerance\""), 2U);
  char heating[32];
  std::snprintf(heating, sizeof heating, "<td>%.1f</td>", rows[0].heating_min);
  EXPECT_NE(html.find(heating), std::string::npos) << "heating minutes of iteration 0";
  EXPECT_NE(html.find("<td>3.5</td>"), std::string::npos) << "scan minutes of iteration 0";
  EXPECT_NE(html.find("<td>15.0</td>"), std::string::npos) << "cell minutes: record to record";
  EXPECT_NE(html.find("<td>35.0</td>"), std::string::npos) << "cell minutes: record to the end";
  char angle[32];
  std::snprintf(angle, sizeof angle, "%.4f", rows[0].model_angle_coefficient);
  EXPECT_NE(html.find(angle), std::string::npos) << "C_theta of iteration 0";
  EXPECT_EQ(html.find(" src="), std::string::npos) << "no external asset";
  EXPECT_EQ(html.find("href=\"http"), std::string::npos) << "no external asset";
}

TEST_F(CyclePage, ACycleWithoutAlarmsSaysSo) {
  write_two_iterations();
  CycleSummary s = summary();
  s.alarms.clear();
  s.ended_unix_s.reset();
  s.stop_reason.clear();
  const auto page = write_cycle_page(dir_, s);
  ASSERT_TRUE(page) << page.error().message;
  const std::string html = text_of(*page);
  EXPECT_NE(html.find("No alarm during the cycle."), std::string::npos);
  EXPECT_NE(html.find("not yet"), std::string::npos) << "an open cycle has no end";
}

TEST_F(CyclePage, IterationsComeInTheirOrderNotTheFoldersNames) {
  for (const int k : {10, 2}) {
    IterationRow row;
    row.iteration = k;
    row.max_mm = 100.0 + k;
    fs::create_directories(dir_ / ("iteration-" + std::to_string(k)));
    std::ofstream(dir_ / ("iteration-" + std::to_string(k)) / "row.json") << row_json(row).dump();
  }
  fs::create_directories(dir_ / ".iteration-3.tmp-abcdef");  // a write under way is not one
  const auto page = write_cycle_page(dir_, summary());
  ASSERT_TRUE(page) << page.error().message;
  const std::string html = text_of(*page);
  ASSERT_NE(html.find("<td>102.00</td>"), std::string::npos);
  EXPECT_LT(html.find("<td>102.00</td>"), html.find("<td>110.00</td>"));
  EXPECT_EQ(html.find("<tr><td>3</td>"), std::string::npos);
}

TEST_F(CyclePage, ABrokenRowIsAnErrorNamingItsFile) {
  fs::create_directories(dir_ / "iteration-0");
  std::ofstream(dir_ / "iteration-0" / "row.json") << "{\"iteration\": 0,";
  const auto page = write_cycle_page(dir_, summary());
  ASSERT_FALSE(page);
  EXPECT_EQ(page.error().code, ErrorCode::InvalidInput);
  EXPECT_NE(page.error().message.find((dir_ / "iteration-0" / "row.json").string()),
            std::string::npos)
      << page.error().message;
  EXPECT_FALSE(fs::exists(dir_ / "index.html"));

  const auto missing = write_cycle_page(dir_ / "no-such-cycle", summary());
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::IoError);
  EXPECT_NE(missing.error().message.find("no-such-cycle"), std::string::npos);
}

// The page is replaced whole: a rewrite swaps it, and a write that fails part way (a file-size
// limit, as a full disk would) leaves the old page and no temporary file.
TEST_F(CyclePage, ThePageIsWrittenAtomically) {
  write_two_iterations();
  std::ofstream(dir_ / "index.html") << "the page of last night\n";
  rlimit saved{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &saved), 0);
  rlimit small = saved;
  small.rlim_cur = 1024;
  const auto previous = std::signal(SIGXFSZ, SIG_IGN);
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  const auto failed = write_cycle_page(dir_, summary());
  ::setrlimit(RLIMIT_FSIZE, &saved);
  std::signal(SIGXFSZ, previous);
  ASSERT_FALSE(failed);
  EXPECT_EQ(failed.error().code, ErrorCode::IoError);
  EXPECT_NE(failed.error().message.find((dir_ / "index.html").string()), std::string::npos)
      << failed.error().message;
  EXPECT_EQ(text_of(dir_ / "index.html"), "the page of last night\n");
  EXPECT_TRUE(hidden_in(dir_).empty()) << "no temporary file stays";

  const auto page = write_cycle_page(dir_, summary());
  ASSERT_TRUE(page) << page.error().message;
  EXPECT_NE(text_of(*page).find("within tolerance"), std::string::npos);
  EXPECT_TRUE(hidden_in(dir_).empty());
}

}  // namespace
}  // namespace hullform::cycle_report
