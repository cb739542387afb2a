// The compare report: every file is written, the per-point CSV carries the footpoints exactly,
// the virtual templates find the known deviation's extremes and follow the JSQS bands, the
// figures are well-formed SVG with their legends, and a directory that cannot be made is an
// IoError naming it.
//
// Set HULLFORM_KEEP_REPORT=DIR to keep a copy of the realistic report in DIR (to look at it).

#include "hullform/io/compare_report.hpp"

#include <gtest/gtest.h>

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "hullform/geometry/deviation.hpp"
#include "hullform/geometry/footpoint.hpp"
#include "hullform/geometry/sampling.hpp"
#include "io_test_support.hpp"

namespace hullform::io {
namespace {

using geometry::BSplineSurface;
using geometry::Vec3;
using test::error_of;
using test::read_file;
using test::TempDir;

/// A bicubic plate, 400 mm along u (x) by 300 mm along v (y), gently doubly curved (one
/// elliptic and one hyperbolic region).
BSplineSurface plate() {
  std::vector<Vec3> net;
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      const double s = i / 3.0, t = j / 3.0;
      const double z =
          30.0 * (s - 0.5) * (s - 0.5) * (1.5 - 2.0 * t) + 18.0 * (t - 0.5) * (t - 0.5);
      net.emplace_back(400.0 * s, 300.0 * t, z);
    }
  }
  return BSplineSurface(3, 3, {0, 0, 0, 0, 1, 1, 1, 1}, {0, 0, 0, 0, 1, 1, 1, 1}, 4, 4,
                        std::move(net));
}

/// The known signed deviation: extremes along v at v = 1, amplitude varying along u.
double known_deviation(double u, double v) {
  const double amplitude = 2.0 + 5.5 * std::cos(2.0 * std::numbers::pi * (u - 0.25));
  return amplitude * (3.0 * v - 1.0) / 2.0;
}

/// Points at known offsets along the normal of a 41 x 31 parameter grid, their footpoints, and
/// a few rejected outliers 60 mm off near the middle frame line.
struct Fixture {
  BSplineSurface design = plate();
  std::vector<Vec3> scan;
  std::vector<double> grid_u, grid_v, known;
  geometry::RegistrationResult result;

  Fixture() {
    for (int i = 0; i <= 40; ++i) {
      for (int j = 0; j <= 30; ++j) {
        const double u = i / 40.0, v = j / 30.0;
        const bool outlier = i == 20 && (j == 5 || j == 25);
        const double d = outlier ? 60.0 : known_deviation(u, v);
        scan.push_back(design.point(u, v) + d * design.normal(u, v));
        grid_u.push_back(u);
        grid_v.push_back(v);
        known.push_back(d);
        result.weights.push_back(outlier ? 0.0 : 1.0);
      }
    }
    const geometry::FootpointSolver solver(design);
    result.footpoints = solver.project_all(scan, 1);
    result.stats = geometry::deviation_stats(result.footpoints);
    result.method = geometry::RegistrationMethod::PointToPlane;
    result.iterations = 4;
    result.converged = true;
    result.inlier_fraction = 1.0 - 2.0 / static_cast<double>(scan.size());
    result.pose_sigma_mm = 0.021;
    result.pose_sigma_deg = 0.0032;
    result.noise_sigma_mm = 0.5;
  }

  CompareReportInput input() const {
    CompareReportInput in;
    in.design = &design;
    in.scan_in_design = scan;
    in.result = &result;
    in.tolerance_mm = 10.0;
    in.frame_line_count = 3;
    in.design_name = "plate.yaml";
    in.scan_name = "scan.xyz";
    in.summary = {{"rms_mm", result.stats.rms_mm},
                  {"max_mm", result.stats.max_mm},
                  {"within_tolerance", false},
                  {"method", "point-to-plane"}};
    return in;
  }
};

std::vector<std::vector<std::string>> read_csv(const std::filesystem::path& file) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(read_file(file));
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> fields;
    std::string field;
    std::istringstream ls(line);
    while (std::getline(ls, field, ',')) fields.push_back(field);
    if (!line.empty() && line.back() == ',') fields.emplace_back();
    rows.push_back(std::move(fields));
  }
  return rows;
}

double to_double(const std::string& text) {
  double x = std::numeric_limits<double>::quiet_NaN();
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), x);
  EXPECT_TRUE(ec == std::errc() && end == text.data() + text.size()) << "'" << text << "'";
  return x;
}

/// Starts with <svg, ends with </svg>, every element closed in order.
::testing::AssertionResult well_formed_svg(const std::string& svg) {
  if (svg.rfind("<svg", 0) != 0) return ::testing::AssertionFailure() << "does not start with <svg";
  std::vector<std::string> open;
  for (std::size_t pos = svg.find('<'); pos != std::string::npos; pos = svg.find('<', pos + 1)) {
    const std::size_t end = svg.find('>', pos);
    if (end == std::string::npos) return ::testing::AssertionFailure() << "unclosed tag at " << pos;
    const std::string tag = svg.substr(pos + 1, end - pos - 1);
    if (tag.find('<') != std::string::npos) {
      return ::testing::AssertionFailure() << "'<' inside a tag at " << pos;
    }
    if (tag.front() == '/') {
      if (open.empty() || open.back() != tag.substr(1)) {
        return ::testing::AssertionFailure()
               << "</" << tag.substr(1) << "> closes " << (open.empty() ? "nothing" : open.back());
      }
      open.pop_back();
    } else if (tag.back() != '/') {
      open.push_back(tag.substr(0, tag.find_first_of(" \n\t")));
    }
  }
  if (!open.empty()) return ::testing::AssertionFailure() << "<" << open.back() << "> not closed";
  if (svg.size() < 7 || svg.compare(svg.size() - 7, 7, "</svg>\n") != 0) {
    return ::testing::AssertionFailure() << "does not end with </svg>";
  }
  return ::testing::AssertionSuccess();
}

const char* const kFiles[] = {"deviation.svg",     "curvature.svg",     "histogram.svg",
                              "template_gaps.svg", "template_gaps.csv", "points.csv",
                              "summary.json",      "index.html"};

TEST(CompareReport, WritesEveryFileAndNothingElse) {
  const Fixture f;
  const TempDir tmp;
  const auto dir = tmp / "reports" / "plate-17";  // parents are created
  const auto written = write_compare_report(dir, f.input());
  ASSERT_TRUE(written) << error_of(written);
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    names.push_back(e.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  std::vector<std::string> expected(std::begin(kFiles), std::end(kFiles));
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(names, expected);  // no temporary files left behind
  for (const char* name : kFiles) {
    EXPECT_GT(std::filesystem::file_size(dir / name), 0u) << name;
  }
  // Writing again over an existing report works (atomic replace).
  EXPECT_TRUE(write_compare_report(dir, f.input()));
}

TEST(CompareReport, PointsCsvHasOneExactRowPerPoint) {
  const Fixture f;
  const TempDir tmp;
  ASSERT_TRUE(write_compare_report(tmp.path(), f.input()));
  const auto rows = read_csv(tmp / "points.csv");
  ASSERT_EQ(rows.size(), f.scan.size() + 1);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"index", "x", "y", "z", "u", "v", "signed_mm",
                                               "distance_mm", "region", "weight"}));
  for (std::size_t i = 0; i < f.scan.size(); ++i) {
    const auto& r = rows[i + 1];
    ASSERT_EQ(r.size(), 10u) << "row " << i;
    const geometry::Footpoint& fp = f.result.footpoints[i];
    EXPECT_EQ(r[0], std::to_string(i));
    // Full precision: every number reads back bit for bit.
    EXPECT_EQ(to_double(r[1]), f.scan[i].x());
    EXPECT_EQ(to_double(r[2]), f.scan[i].y());
    EXPECT_EQ(to_double(r[3]), f.scan[i].z());
    EXPECT_EQ(to_double(r[4]), fp.u);
    EXPECT_EQ(to_double(r[5]), fp.v);
    EXPECT_EQ(to_double(r[6]), fp.signed_distance_mm);
    EXPECT_EQ(to_double(r[7]), fp.distance_mm);
    EXPECT_EQ(r[8], geometry::to_string(fp.region));
    EXPECT_EQ(to_double(r[9]), f.result.weights[i]);
    // The fixture itself: footpoints recover the known offsets.
    EXPECT_NEAR(fp.signed_distance_mm, f.known[i], 1e-6) << "point " << i;
  }
}

/// The known function's largest |deviation| among the grid points within the band of line t.
struct Expected {
  double gap = 0, at_v = 0;
  std::size_t points = 0;
};
Expected expected_gap(const Fixture& f, double t, double band_mm) {
  Expected e;
  double worst = -1;
  for (std::size_t i = 0; i < f.scan.size(); ++i) {
    if (f.result.weights[i] == 0) continue;
    const double su = f.design.derivatives(t, f.grid_v[i]).du.norm();
    if (std::abs(f.grid_u[i] - t) * su > band_mm) continue;
    ++e.points;
    if (std::abs(f.known[i]) > worst) {
      worst = std::abs(f.known[i]);
      e.gap = f.known[i];
      e.at_v = f.grid_v[i];
    }
  }
  return e;
}

TEST(CompareReport, TemplateGapsFindTheKnownExtremesAndFollowTheBands) {
  const Fixture f;
  const TempDir tmp;
  ASSERT_TRUE(write_compare_report(tmp.path(), f.input()));  // 3 evenly spaced lines
  const auto rows = read_csv(tmp / "template_gaps.csv");
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"line", "u", "position_mm", "points", "max_gap_mm",
                                               "at_v", "at_mm", "verdict"}));
  const double lines[] = {0.25, 0.5, 0.75};
  // Amplitude 7.5 at u = 0.25 (out of limit), ~3.3 near 0.5, -3.5 at 0.75 (within limit).
  const char* const verdicts[] = {"out_of_limit", "within_limit", "within_limit"};
  for (int k = 0; k < 3; ++k) {
    const auto& r = rows[static_cast<std::size_t>(k) + 1];
    ASSERT_EQ(r.size(), 8u);
    EXPECT_EQ(r[0], std::to_string(k + 1));
    EXPECT_NEAR(to_double(r[1]), lines[k], 1e-15);
    EXPECT_NEAR(to_double(r[2]), 400.0 * lines[k], 2.0);  // arc length ~ x on a gentle plate
    const Expected e = expected_gap(f, lines[k], 15.0);
    EXPECT_EQ(r[3], std::to_string(e.points)) << "line " << k + 1;
    EXPECT_NEAR(to_double(r[4]), e.gap, 1e-6) << "line " << k + 1;
    EXPECT_NEAR(to_double(r[5]), e.at_v, 1e-6);
    EXPECT_NEAR(to_double(r[6]), 300.0 * e.at_v, 3.0);
    EXPECT_EQ(r[7], verdicts[k]) << "gap " << r[4];
    EXPECT_EQ(r[7], to_string(template_verdict(e.gap)));
  }
  // The two 60 mm outliers next to line 2 were rejected and must not be its gap.
  EXPECT_LT(std::abs(to_double(rows[2][4])), 5.0);
}

TEST(CompareReport, GivenFrameLinesAreSortedAndFiltered) {
  const Fixture f;
  CompareReportInput in = f.input();
  in.frame_lines = {0.75, 0.25, 1.2, 0.5, 0.9, -0.1};
  const auto gaps = compute_template_gaps(in);
  ASSERT_EQ(gaps.size(), 4u);
  const double lines[] = {0.25, 0.5, 0.75, 0.9};
  const TemplateVerdict verdicts[] = {TemplateVerdict::OutOfLimit, TemplateVerdict::WithinLimit,
                                      TemplateVerdict::WithinLimit,
                                      TemplateVerdict::WithinStandard};
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_EQ(gaps[k].line, static_cast<int>(k) + 1);
    EXPECT_DOUBLE_EQ(gaps[k].u_normalised, lines[k]);
    EXPECT_DOUBLE_EQ(gaps[k].band_mm, 15.0);
    const Expected e = expected_gap(f, lines[k], 15.0);
    EXPECT_NEAR(gaps[k].max_gap_mm, e.gap, 1e-6);
    EXPECT_EQ(gaps[k].points, e.points);
    EXPECT_EQ(gaps[k].profile.size(), e.points);
    EXPECT_EQ(gaps[k].verdict, verdicts[k]) << "gap " << gaps[k].max_gap_mm;
  }
  EXPECT_LT(gaps[2].max_gap_mm, 0.0);  // the negative side at u = 0.75
  EXPECT_LT(gaps[3].max_gap_mm, 0.0);
  // Lines closer than 30 mm to each other or to the edge get half that spacing as the band.
  in.frame_lines = {0.5, 0.52, 0.98};
  const auto close = compute_template_gaps(in);
  ASSERT_EQ(close.size(), 3u);
  EXPECT_NEAR(close[0].band_mm, 0.5 * 0.02 * 400.0, 0.1);
  EXPECT_NEAR(close[2].band_mm, 0.5 * 0.02 * 400.0, 0.1);
}

TEST(CompareReport, VerdictBands) {
  EXPECT_EQ(template_verdict(0.0), TemplateVerdict::WithinStandard);
  EXPECT_EQ(template_verdict(-2.5), TemplateVerdict::WithinStandard);
  EXPECT_EQ(template_verdict(2.5001), TemplateVerdict::WithinLimit);
  EXPECT_EQ(template_verdict(-5.0), TemplateVerdict::WithinLimit);
  EXPECT_EQ(template_verdict(5.01), TemplateVerdict::OutOfLimit);
  EXPECT_EQ(template_verdict(std::nan("")), TemplateVerdict::OutOfLimit);
  EXPECT_STREQ(to_string(TemplateVerdict::NoData), "no_data");
}

TEST(CompareReport, FiguresAreWellFormedWithLegends) {
  const Fixture f;
  const TempDir tmp;
  ASSERT_TRUE(write_compare_report(tmp.path(), f.input()));
  const std::map<std::string, std::vector<std::string>> legends = {
      {"deviation.svg",
       {"Signed deviation", "above", "below", "+tol", "rejected (2)", ">mm<", "F1", "F3",
        "NOT WITHIN TOLERANCE", "plate.yaml", "scan.xyz"}},
      {"curvature.svg", {"Gaussian curvature", "K (1/m\u00b2)", "elliptic", "hyperbolic"}},
      {"histogram.svg", {"signed deviation (mm)", "points", "tolerance 10.0"}},
      {"template_gaps.svg", {"JSQS", "F1", "F3", "OUT OF LIMIT", "within limit"}},
  };
  for (const auto& [name, needles] : legends) {
    const std::string svg = read_file(tmp / name);
    EXPECT_TRUE(well_formed_svg(svg)) << name;
    for (const std::string& needle : needles) {
      EXPECT_NE(svg.find(needle), std::string::npos) << name << " lacks '" << needle << "'";
    }
  }
  // The deviation scale: max(7.5 mm kept, 10 mm tolerance) -> +-10 mm; the outliers don't set it.
  const std::string dev = read_file(tmp / "deviation.svg");
  EXPECT_NE(dev.find(">+10.0<"), std::string::npos);
  EXPECT_EQ(dev.find(">+60"), std::string::npos);
  EXPECT_EQ(dev.find(">+12.5<"), std::string::npos);
}

TEST(CompareReport, SummaryJsonAndIndexPage) {
  const Fixture f;
  const TempDir tmp;
  const CompareReportInput in = f.input();
  ASSERT_TRUE(write_compare_report(tmp.path(), in));
  const auto summary = nlohmann::ordered_json::parse(read_file(tmp / "summary.json"));
  EXPECT_EQ(summary, in.summary);
  EXPECT_EQ(read_file(tmp / "summary.json"), in.summary.dump(2) + "\n");

  const std::string html = read_file(tmp / "index.html");
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  for (const char* figure :
       {"deviation.svg", "curvature.svg", "histogram.svg", "template_gaps.svg"}) {
    EXPECT_NE(html.find(std::string("src=\"") + figure + "\""), std::string::npos) << figure;
  }
  for (const char* text :
       {"max deviation", "RMS", "mean |deviation|", "95th percentile", "iterations", "converged",
        "within tolerance", "point-to-plane", "inlier fraction", "pose &sigma;", "out of limit",
        "F3", "Not within tolerance"}) {
    EXPECT_NE(html.find(text), std::string::npos) << text;
  }
  EXPECT_EQ(html.find("http"), std::string::npos);  // no external assets
}

TEST(CompareReport, DirectoryThatCannotBeCreatedIsIoErrorNamingIt) {
  const Fixture f;
  const TempDir tmp;
  test::write_file(tmp / "not-a-dir", "x");
  const auto dir = tmp / "not-a-dir" / "report";
  const auto written = write_compare_report(dir, f.input());
  ASSERT_FALSE(written);
  EXPECT_EQ(written.error().code, ErrorCode::IoError);
  EXPECT_NE(written.error().message.find(dir.string()), std::string::npos)
      << written.error().message;
  // A path that is a file.
  const auto file = write_compare_report(tmp / "not-a-dir", f.input());
  ASSERT_FALSE(file);
  EXPECT_EQ(file.error().code, ErrorCode::IoError);
  EXPECT_NE(file.error().message.find("not-a-dir"), std::string::npos);
}

TEST(CompareReport, EmptyScanStillWritesAReport) {
  const BSplineSurface design = plate();
  const geometry::RegistrationResult result;
  CompareReportInput in;
  in.design = &design;
  in.result = &result;
  const TempDir tmp;
  ASSERT_TRUE(write_compare_report(tmp.path(), in));
  EXPECT_TRUE(well_formed_svg(read_file(tmp / "deviation.svg")));
  const auto rows = read_csv(tmp / "template_gaps.csv");
  ASSERT_EQ(rows.size(), 6u);  // 5 evenly spaced lines by default
  ASSERT_EQ(rows[1].size(), 8u);
  EXPECT_NEAR(to_double(rows[1][1]), 1.0 / 6.0, 1e-15);
  EXPECT_EQ(rows[1][3], "0");
  EXPECT_EQ(rows[1][4], "");
  EXPECT_EQ(rows[1][7], "no_data");
}

/// A scan as the cell produces it: 1433 random points, 0.5 mm noise, a formed plate off the
/// design by a smooth field, 3% gross outliers rejected by the fit.
TEST(CompareReport, RealisticScan) {
  const BSplineSurface design = plate();
  geometry::SampleOptions options;
  options.count = 1433;
  options.noise_sigma_mm = 0.5;
  options.seed = 7;
  const auto samples = geometry::sample_surface(design, options);
  std::vector<Vec3> scan;
  geometry::RegistrationResult result;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const auto& s = samples[i];
    const bool outlier = i % 33 == 0;
    const double formed = 6.0 * std::sin(std::numbers::pi * s.u) * (s.v - 0.4) +
                          3.0 * std::cos(3.0 * s.u + 2.0 * s.v);
    scan.push_back(s.point + (formed + (outlier ? 40.0 + 0.1 * static_cast<double>(i % 7) : 0.0)) *
                                 design.normal(s.u, s.v));
    result.weights.push_back(outlier ? 0.0 : 1.0);
  }
  const geometry::FootpointSolver solver(design);
  result.footpoints = solver.project_all(scan, 1);
  result.stats = geometry::deviation_stats(result.footpoints);
  result.iterations = 5;
  result.converged = true;
  result.inlier_fraction = 1.0 - 44.0 / 1433.0;
  CompareReportInput in;
  in.design = &design;
  in.scan_in_design = scan;
  in.result = &result;
  in.design_name = "plate.yaml";
  in.scan_name = "scan-0007.xyz";
  in.frame_lines = {0.15, 0.35, 0.55, 0.75, 0.9};
  const TempDir tmp;
  ASSERT_TRUE(write_compare_report(tmp.path(), in));
  for (const char* name : kFiles) EXPECT_TRUE(std::filesystem::exists(tmp / name)) << name;
  EXPECT_EQ(read_csv(tmp / "points.csv").size(), 1434u);
  if (const char* keep = std::getenv("HULLFORM_KEEP_REPORT")) {
    ASSERT_TRUE(write_compare_report(keep, in));
  }
}

}  // namespace
}  // namespace hullform::io
