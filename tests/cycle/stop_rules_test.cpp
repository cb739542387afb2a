#include "hullform/cycle/stop_rules.hpp"

#include <gtest/gtest.h>

#include <vector>

namespace hullform::cycle {
namespace {

ShapeFigures figures(double max_mm, double rms_mm) { return {max_mm, rms_mm, 1000}; }

TEST(StopRules, AFallingDeviationIsProgress) {
  const std::vector history = {figures(60, 20), figures(40, 12), figures(25, 7), figures(15, 4)};
  EXPECT_FALSE(no_progress(history));
}

TEST(StopRules, TwoScansThatImproveNeitherFigureStopTheCycle) {
  const std::vector history = {figures(60, 20), figures(30, 9), figures(30.2, 9.1),
                               figures(29.8, 8.95)};
  EXPECT_TRUE(no_progress(history));
  // One stalled scan is not yet two.
  EXPECT_FALSE(no_progress(std::span(history).first(3)));
}

TEST(StopRules, EitherFigureFallingEnoughCountsAsProgress) {
  // The largest deviation stalls at an edge while the RMS keeps falling: still heating well.
  const std::vector history = {figures(60, 20), figures(30, 9), figures(30, 8), figures(30, 7)};
  EXPECT_FALSE(no_progress(history));
}

TEST(StopRules, AScanWorseThanTheBestIsNoProgressEvenAfterAGoodOne) {
  // Progress is judged against the best so far, not the scan before: an overshoot that a
  // later scan only partly recovers is no progress.
  const std::vector history = {figures(60, 20), figures(20, 6), figures(35, 11), figures(22, 6.5)};
  EXPECT_TRUE(no_progress(history));
}

TEST(StopRules, TooFewScansTellNothing) {
  EXPECT_FALSE(no_progress(std::vector<ShapeFigures>{}));
  EXPECT_FALSE(no_progress(std::vector{figures(50, 10)}));
  EXPECT_FALSE(no_progress(std::vector{figures(50, 10), figures(50, 10)}));
}

TEST(StopRules, TheRuleIsTheCallersToSet) {
  const std::vector history = {figures(60, 20), figures(30, 9), figures(29, 8.7)};
  ProgressRule one_scan;
  one_scan.stalled_iterations = 1;
  one_scan.min_relative_gain = 0.05;
  EXPECT_TRUE(no_progress(history, one_scan));  // 3.3 % on both: below 5 %
  one_scan.min_relative_gain = 0.03;
  EXPECT_FALSE(no_progress(history, one_scan));
}

TEST(StopRules, ReasonsReadAsTheReportsPrintThem) {
  EXPECT_EQ(to_string(StopReason::WithinTolerance), "within tolerance");
  EXPECT_EQ(to_string(StopReason::NoProgress), "no progress for two iterations");
}

}  // namespace
}  // namespace hullform::cycle
