// The compare report: derived data (plan view, scale, virtual templates), the CSV, JSON and
// HTML files, and writing it all atomically. The SVG figures are in compare_report_svg.cpp.

#include "hullform/io/compare_report.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <system_error>
#include <utility>

#include "compare_report_detail.hpp"
#include "file_util.hpp"
#include "hullform/core/expects.hpp"
#include "hullform/core/html.hpp"

namespace hullform::io {

using geometry::BSplineSurface;
using geometry::Vec2;
using geometry::Vec3;

const char* to_string(TemplateVerdict verdict) {
  switch (verdict) {
    case TemplateVerdict::WithinStandard:
      return "within_standard";
    case TemplateVerdict::WithinLimit:
      return "within_limit";
    case TemplateVerdict::OutOfLimit:
      return "out_of_limit";
    case TemplateVerdict::NoData:
      return "no_data";
  }
  return "no_data";
}

TemplateVerdict template_verdict(double gap_mm) {
  const double a = std::abs(gap_mm);
  if (!(a <= kJsqsLimitMm)) return TemplateVerdict::OutOfLimit;  // NaN is out too
  return a <= kJsqsStandardMm ? TemplateVerdict::WithinStandard : TemplateVerdict::WithinLimit;
}

namespace detail {

// === Plan view

PlanView make_plan_view(const BSplineSurface& design) {
  const geometry::ParamDomain dom = design.domain();
  constexpr int kGrid = 25;
  std::vector<Vec3> samples;
  samples.reserve(kGrid * kGrid);
  Vec3 centroid = Vec3::Zero();
  Vec3 mean_normal = Vec3::Zero();
  for (int i = 0; i < kGrid; ++i) {
    const double u = dom.u_min + (dom.u_max - dom.u_min) * i / (kGrid - 1);
    for (int j = 0; j < kGrid; ++j) {
      const double v = dom.v_min + (dom.v_max - dom.v_min) * j / (kGrid - 1);
      samples.push_back(design.point(u, v));
      centroid += samples.back();
      mean_normal += design.normal(u, v);
    }
  }
  centroid /= static_cast<double>(samples.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const Vec3& p : samples) cov += (p - centroid) * (p - centroid).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);  // ascending eigenvalues

  PlanView view;
  view.e3 = eig.eigenvectors().col(0).normalized();
  if (view.e3.dot(mean_normal) < 0) view.e3 = -view.e3;
  const double v_mid = 0.5 * (dom.v_min + dom.v_max);
  Vec3 along_u = design.point(dom.u_max, v_mid) - design.point(dom.u_min, v_mid);
  along_u -= along_u.dot(view.e3) * view.e3;
  if (along_u.norm() < 1e-9 * (1.0 + cov.trace())) {
    along_u = eig.eigenvectors().col(2);
    along_u -= along_u.dot(view.e3) * view.e3;
  }
  view.e1 = along_u.normalized();
  view.e2 = view.e3.cross(view.e1).normalized();

  // The plan box of the outline (boundary) and the grid, so the box starts at (0, 0).
  view.origin = centroid;
  Vec2 lo = Vec2::Constant(std::numeric_limits<double>::infinity());
  Vec2 hi = -lo;
  auto extend = [&](const Vec3& p) {
    const Vec2 q = view.project(p);
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
  };
  for (const Vec3& p : samples) extend(p);
  constexpr int kEdge = 200;
  for (int k = 0; k <= kEdge; ++k) {
    const double s = static_cast<double>(k) / kEdge;
    const double u = dom.u_min + (dom.u_max - dom.u_min) * s;
    const double v = dom.v_min + (dom.v_max - dom.v_min) * s;
    extend(design.point(u, dom.v_min));
    extend(design.point(u, dom.v_max));
    extend(design.point(dom.u_min, v));
    extend(design.point(dom.u_max, v));
  }
  view.origin = centroid + lo.x() * view.e1 + lo.y() * view.e2;
  view.extent = (hi - lo).cwiseMax(Vec2::Constant(1e-6));
  return view;
}

// === Numbers

double nice_ceil(double x) {
  if (!(x > 0) || !std::isfinite(x)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(x)));
  for (const double m : {1.0, 2.0, 2.5, 5.0, 10.0}) {
    if (m * p >= x * (1 - 1e-12)) return m * p;
  }
  return 10.0 * p;
}

double nice_step(double range, int target) {
  if (!(range > 0) || !std::isfinite(range) || target < 1) return 1.0;
  const double raw = range / target;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  double best = p;
  for (const double m : {1.0, 2.0, 2.5, 5.0, 10.0}) {
    if (std::abs(std::log(m * p / raw)) < std::abs(std::log(best / raw))) best = m * p;
  }
  return best;
}

std::string fixed(double value, int decimals) {
  if (!std::isfinite(value)) return std::isnan(value) ? "nan" : (value > 0 ? "inf" : "-inf");
  std::array<char, 64> buf{};
  std::snprintf(buf.data(), buf.size(), "%.*f", decimals, value);
  std::string s(buf.data());
  if (s.front() == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);
  return s;
}

std::string signed_fixed(double value, int decimals) {
  std::string s = fixed(value, decimals);
  if (s.front() != '-' && s.find_first_not_of("0.") != std::string::npos) s.insert(0, "+");
  return s;
}

// === Colour

namespace {

Rgb from_hex(unsigned value) {
  return {((value >> 16) & 0xff) / 255.0, ((value >> 8) & 0xff) / 255.0, (value & 0xff) / 255.0};
}

template <std::size_t N>
Rgb interpolate(const std::array<unsigned, N>& stops, double t) {
  if (!std::isfinite(t)) return from_hex(0x808080);
  const double s = (std::clamp(t, -1.0, 1.0) + 1.0) * 0.5 * static_cast<double>(N - 1);
  const std::size_t k = std::min(static_cast<std::size_t>(s), N - 2);
  const double f = s - static_cast<double>(k);
  const Rgb a = from_hex(stops[k]);
  const Rgb b = from_hex(stops[k + 1]);
  return {a.r + (b.r - a.r) * f, a.g + (b.g - a.g) * f, a.b + (b.b - a.b) * f};
}

}  // namespace

std::string hex(const Rgb& c) {
  auto byte = [](double x) {
    return static_cast<unsigned>(std::lround(std::clamp(x, 0.0, 1.0) * 255.0));
  };
  std::array<char, 8> buf{};
  std::snprintf(buf.data(), buf.size(), "#%02x%02x%02x", byte(c.r), byte(c.g), byte(c.b));
  return buf.data();
}

Rgb deviation_colour(double t) {
  // ColorBrewer RdBu-11, from blue (negative) to red (positive).
  static constexpr std::array<unsigned, 11> kStops = {0x053061, 0x2166ac, 0x4393c3, 0x92c5de,
                                                      0xd1e5f0, 0xf7f7f7, 0xfddbc7, 0xf4a582,
                                                      0xd6604d, 0xb2182b, 0x67001f};
  return interpolate(kStops, t);
}

Rgb curvature_colour(double t) {
  // ColorBrewer PuOr-11, from purple (negative) to orange/brown (positive).
  static constexpr std::array<unsigned, 11> kStops = {0x2d004b, 0x542788, 0x8073ac, 0xb2abd2,
                                                      0xd8daeb, 0xf7f7f7, 0xfee0b6, 0xfdb863,
                                                      0xe08214, 0xb35806, 0x7f3b08};
  return interpolate(kStops, t);
}

double ReportData::weight(std::size_t i) const {
  const std::vector<double>& w = input->result->weights;
  return w.empty() ? 1.0 : w[i];
}

}  // namespace detail

// === Virtual templates

namespace {

/// Cumulative arc length of a curve c(t), t in [t0, t1], sampled at n + 1 points.
class ArcTable {
 public:
  template <typename Curve>
  ArcTable(double t0, double t1, int n, Curve&& curve) : t0_(t0), t1_(t1) {
    s_.reserve(static_cast<std::size_t>(n) + 1);
    s_.push_back(0.0);
    Vec3 prev = curve(t0);
    for (int k = 1; k <= n; ++k) {
      const Vec3 p = curve(t0 + (t1 - t0) * k / n);
      s_.push_back(s_.back() + (p - prev).norm());
      prev = p;
    }
  }
  [[nodiscard]] double length() const { return s_.back(); }
  /// Arc length at t (linear between samples; clamped to the range).
  [[nodiscard]] double at(double t) const {
    if (!(t1_ > t0_)) return 0.0;
    const double n = static_cast<double>(s_.size() - 1);
    const double x = std::clamp((t - t0_) / (t1_ - t0_), 0.0, 1.0) * n;
    const std::size_t k = std::min(static_cast<std::size_t>(x), s_.size() - 2);
    const double f = x - static_cast<double>(k);
    return s_[k] + (s_[k + 1] - s_[k]) * f;
  }

 private:
  double t0_, t1_;
  std::vector<double> s_;
};

constexpr double kMaxBandMm = 15.0;

}  // namespace

std::vector<TemplateGap> compute_template_gaps(const CompareReportInput& input) {
  HF_EXPECTS(input.design != nullptr && input.result != nullptr);
  const BSplineSurface& design = *input.design;
  const std::vector<geometry::Footpoint>& feet = input.result->footpoints;
  const std::vector<double>& weights = input.result->weights;
  const geometry::ParamDomain dom = design.domain();
  const double u_span = dom.u_max - dom.u_min;

  std::vector<double> lines;
  if (input.frame_lines.empty()) {
    const int count = std::max(input.frame_line_count, 0);
    for (int i = 1; i <= count; ++i) lines.push_back(static_cast<double>(i) / (count + 1));
  } else {
    for (const double t : input.frame_lines) {
      if (std::isfinite(t) && t > 0 && t < 1) lines.push_back(t);
    }
    std::sort(lines.begin(), lines.end());
    lines.erase(std::unique(lines.begin(), lines.end()), lines.end());
  }

  const double v_mid = 0.5 * (dom.v_min + dom.v_max);
  const ArcTable along_u(dom.u_min, dom.u_max, 512,
                         [&](double u) { return design.point(u, v_mid); });
  std::vector<TemplateGap> gaps;
  for (std::size_t k = 0; k < lines.size(); ++k) {
    TemplateGap gap;
    gap.line = static_cast<int>(k) + 1;
    gap.u_normalised = lines[k];
    gap.u = dom.u_min + u_span * lines[k];
    gap.position_mm = along_u.at(gap.u);
    const double prev = k == 0 ? 0.0 : lines[k - 1];
    const double next = k + 1 == lines.size() ? 1.0 : lines[k + 1];
    const double spacing = std::min(lines[k] - prev, next - lines[k]);
    gap.band_mm = std::min(0.5 * spacing * along_u.length(), kMaxBandMm);

    const double u_line = gap.u;
    const ArcTable along_v(dom.v_min, dom.v_max, 512,
                           [&](double v) { return design.point(u_line, v); });
    gap.length_mm = along_v.length();
    // A conservative u window from the smallest |S_u| on the line; the exact test below.
    double min_su = std::numeric_limits<double>::infinity();
    for (int j = 0; j <= 64; ++j) {
      const double v = dom.v_min + (dom.v_max - dom.v_min) * j / 64.0;
      min_su = std::min(min_su, design.derivatives(u_line, v).du.norm());
    }
    const double u_window = min_su > 0 ? 2.0 * gap.band_mm / min_su : u_span;

    double worst = -1;
    for (std::size_t i = 0; i < feet.size(); ++i) {
      const geometry::Footpoint& f = feet[i];
      if (!weights.empty() && !(weights[i] > 0)) continue;
      if (!std::isfinite(f.signed_distance_mm) || !std::isfinite(f.u) || !std::isfinite(f.v)) {
        continue;
      }
      const double du = std::abs(f.u - u_line);
      if (du > u_window) continue;
      if (du * design.derivatives(u_line, f.v).du.norm() > gap.band_mm) continue;
      const double at_mm = along_v.at(f.v);
      gap.profile.emplace_back(at_mm, f.signed_distance_mm);
      ++gap.points;
      if (std::abs(f.signed_distance_mm) > worst) {
        worst = std::abs(f.signed_distance_mm);
        gap.max_gap_mm = f.signed_distance_mm;
        gap.at_v = f.v;
        gap.at_mm = at_mm;
      }
    }
    std::sort(gap.profile.begin(), gap.profile.end(),
              [](const Vec2& a, const Vec2& b) { return a.x() < b.x(); });
    gap.verdict = gap.points == 0 ? TemplateVerdict::NoData : template_verdict(gap.max_gap_mm);
    gaps.push_back(std::move(gap));
  }
  return gaps;
}

// === Files

namespace {

using detail::append_double;
using detail::fixed;

std::string points_csv(const detail::ReportData& data) {
  const CompareReportInput& in = *data.input;
  std::string out = "index,x,y,z,u,v,signed_mm,distance_mm,region,weight\n";
  out.reserve(out.size() + data.size() * 160);
  for (std::size_t i = 0; i < data.size(); ++i) {
    const Vec3& p = in.scan_in_design[i];
    const geometry::Footpoint& f = in.result->footpoints[i];
    out += std::to_string(i);
    for (const double x : {p.x(), p.y(), p.z(), f.u, f.v, f.signed_distance_mm, f.distance_mm}) {
      out += ',';
      append_double(out, x);
    }
    out += ',';
    out += geometry::to_string(f.region);
    out += ',';
    append_double(out, data.weight(i));
    out += '\n';
  }
  return out;
}

std::string template_gaps_csv(const std::vector<TemplateGap>& gaps) {
  std::string out = "line,u,position_mm,points,max_gap_mm,at_v,at_mm,verdict\n";
  for (const TemplateGap& g : gaps) {
    out += std::to_string(g.line);
    out += ',';
    append_double(out, g.u);
    out += ',';
    append_double(out, g.position_mm);
    out += ',';
    out += std::to_string(g.points);
    for (const double x : {g.max_gap_mm, g.at_v, g.at_mm}) {
      out += ',';
      if (g.points == 0) continue;  // empty fields: nothing was measured there
      append_double(out, x);
    }
    out += ',';
    out += to_string(g.verdict);
    out += '\n';
  }
  return out;
}

const char* verdict_text(TemplateVerdict v) {
  switch (v) {
    case TemplateVerdict::WithinStandard:
      return "within standard";
    case TemplateVerdict::WithinLimit:
      return "within limit";
    case TemplateVerdict::OutOfLimit:
      return "out of limit";
    case TemplateVerdict::NoData:
      return "no data";
  }
  return "no data";
}

const char* verdict_class(TemplateVerdict v) {
  switch (v) {
    case TemplateVerdict::WithinStandard:
      return "ok";
    case TemplateVerdict::WithinLimit:
      return "warn";
    case TemplateVerdict::OutOfLimit:
      return "bad";
    case TemplateVerdict::NoData:
      return "none";
  }
  return "none";
}

std::string html_row(std::string_view name, const std::string& value,
                     std::string_view css_class = {}) {
  std::string out = "<tr><th>";
  out += name;
  out += "</th><td";
  if (!css_class.empty()) {
    out += " class=\"";
    out += css_class;
    out += '"';
  }
  out += '>';
  out += value;
  out += "</td></tr>\n";
  return out;
}

std::string index_html(const detail::ReportData& data) {
  const CompareReportInput& in = *data.input;
  const geometry::RegistrationResult& r = *in.result;
  const geometry::DeviationStats& s = r.stats;
  const std::string title =
      "Compare report: " + html_escaped(in.scan_name.empty() ? "scan" : in.scan_name) + " vs " +
      html_escaped(in.design_name.empty() ? "design" : in.design_name);
  std::string h;
  h += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>";
  h += title;
  h += "</title>\n<style>\n"
       "body{font-family:'DejaVu Sans',Helvetica,Arial,sans-serif;margin:24px auto;"
       "max-width:1000px;color:#222;line-height:1.4}\n"
       "h1{font-size:1.5em;margin-bottom:0.2em}h2{font-size:1.2em;margin-top:1.6em;"
       "border-bottom:1px solid #ccc}\n"
       "table{border-collapse:collapse;margin:0.5em 0}th,td{padding:3px 10px;"
       "border-bottom:1px solid #e4e4e4;text-align:left}\n"
       "td.num{text-align:right;font-variant-numeric:tabular-nums}\n"
       ".ok{color:#1a7f37;font-weight:bold}.warn{color:#b26b00;font-weight:bold}"
       ".bad{color:#c62828;font-weight:bold}.none{color:#777}\n"
       "img{max-width:100%;border:1px solid #ddd}p.how{color:#444;font-size:0.95em}\n"
       "</style>\n</head>\n<body>\n<h1>";
  h += title;
  h += "</h1>\n";

  const bool ok = data.within_tolerance;
  h += "<p class=\"" + std::string(ok ? "ok" : "bad") + "\">" +
       (ok ? "Within tolerance" : "Not within tolerance") + " (&plusmn;" +
       fixed(in.tolerance_mm, 1) + " mm): max deviation " + fixed(s.max_mm, 2) + " mm, RMS " +
       fixed(s.rms_mm, 2) + " mm.</p>\n";

  h += "<h2>Summary</h2>\n<table>\n";
  h += html_row("design", html_escaped(in.design_name));
  h += html_row("scan", html_escaped(in.scan_name));
  h += html_row("points", std::to_string(data.size()) + " (" + std::to_string(data.rejected) +
                              " rejected by the robust fit)");
  h += html_row("max deviation", fixed(s.max_mm, 2) + " mm");
  h += html_row("RMS", fixed(s.rms_mm, 2) + " mm");
  h += html_row("mean |deviation|", fixed(s.mean_abs_mm, 2) + " mm");
  h += html_row("mean signed deviation", detail::signed_fixed(s.mean_signed_mm, 2) + " mm");
  h += html_row("signed range", detail::signed_fixed(s.min_signed_mm, 2) + " &hellip; " +
                                    detail::signed_fixed(s.max_signed_mm, 2) + " mm");
  h += html_row("95th percentile", fixed(s.p95_mm, 2) + " mm");
  h += html_row("tolerance", "&plusmn;" + fixed(in.tolerance_mm, 2) + " mm");
  h += html_row("within tolerance", ok ? "yes" : "no", ok ? "ok" : "bad");
  h += html_row("method", geometry::to_string(r.method));
  h += html_row("iterations", std::to_string(r.iterations));
  h += html_row("converged", r.converged ? "yes" : "no", r.converged ? "" : "bad");
  h += html_row("inlier fraction", fixed(100.0 * r.inlier_fraction, 1) + " %");
  h += html_row("pose &sigma; (1&sigma;)",
                fixed(r.pose_sigma_mm, 3) + " mm, " + fixed(r.pose_sigma_deg, 4) + "&deg;");
  h += html_row("noise &sigma;", fixed(r.noise_sigma_mm, 3) + " mm");
  if (r.flipped) h += html_row("placement", "turned over (matched upside down)");
  if (in.summary.is_object() && in.summary.contains("elapsed_ms") &&
      in.summary["elapsed_ms"].is_number()) {
    h += html_row("compute time", fixed(in.summary["elapsed_ms"].get<double>(), 1) + " ms");
  }
  h += "</table>\n<p class=\"how\">Distances are minimum distances from each aligned scan point "
       "to the design surface (footpoints over the closed domain); signed deviation is positive "
       "on the side the design's normal points to. The full numbers are in "
       "<a href=\"summary.json\">summary.json</a> and, per point, "
       "<a href=\"points.csv\">points.csv</a>.</p>\n";

  h += "<h2>Deviation map</h2>\n<img src=\"deviation.svg\" alt=\"signed deviation map\">\n"
       "<p class=\"how\">Plan view of the plate, looking down the design's normal. Each dot is a "
       "scan point coloured by its signed deviation; the background is interpolated from the "
       "nearest points. Blue: the plate lies below the design, red: above, white: on it. The "
       "scale is &plusmn;" +
       fixed(data.scale_limit_mm, 1) +
       " mm (the larger of the largest deviation and the tolerance, rounded up), the same on "
       "every report with deviations within tolerance. Grey crosses are points the robust fit "
       "rejected (not used, not coloured); circled are the largest deviations above and below; "
       "dashed lines are the frame lines of the templates below.</p>\n";

  h += "<h2>Gaussian curvature of the design</h2>\n"
       "<img src=\"curvature.svg\" alt=\"Gaussian curvature map\">\n"
       "<p class=\"how\">Gaussian curvature K of the design surface in 1/m&sup2;, same plan view. "
       "Orange: elliptic (K &gt; 0, bowl-shaped), purple: hyperbolic (K &lt; 0, "
       "saddle-shaped), white: developable or flat (K = 0).</p>\n";

  h += "<h2>Deviation histogram</h2>\n<img src=\"histogram.svg\" alt=\"deviation histogram\">\n"
       "<p class=\"how\">How many points lie at each signed deviation; the dashed lines are the "
       "tolerance. A narrow peak at zero is a good plate; a shifted or wide peak is systematic "
       "shape error, a long tail is local error (or outliers, drawn grey).</p>\n";

  h += "<h2>Virtual templates</h2>\n"
       "<img src=\"template_gaps.svg\" alt=\"template gap profiles\">\n"
       "<p class=\"how\">The plate cut at frame lines u = const, as wooden templates would be "
       "set on it: each profile is the signed deviation of the scan points near the line "
       "against the position along it. Green band: JSQS standard (&plusmn;2.5 mm), amber: "
       "limit (&plusmn;5 mm). Numbers in <a href=\"template_gaps.csv\">template_gaps.csv</a>.</p>\n"
       "<table>\n<tr><th>line</th><th>u</th><th>position (mm)</th><th>points</th>"
       "<th>largest gap (mm)</th><th>at (mm along line)</th><th>verdict</th></tr>\n";
  for (const TemplateGap& g : data.gaps) {
    const bool has = g.points > 0;
    h += "<tr><td>F" + std::to_string(g.line) + "</td><td class=\"num\">" +
         fixed(g.u_normalised, 3) + "</td><td class=\"num\">" + fixed(g.position_mm, 1) +
         "</td><td class=\"num\">" + std::to_string(g.points) + "</td><td class=\"num\">" +
         (has ? detail::signed_fixed(g.max_gap_mm, 2) : "&ndash;") + "</td><td class=\"num\">" +
         (has ? fixed(g.at_mm, 1) : "&ndash;") + "</td><td class=\"" + verdict_class(g.verdict) +
         "\">" + verdict_text(g.verdict) + "</td></tr>\n";
  }
  h += "</table>\n</body>\n</html>\n";
  return h;
}

}  // namespace

Result<void> write_compare_report(const std::filesystem::path& dir,
                                  const CompareReportInput& input) {
  HF_EXPECTS(input.design != nullptr && input.result != nullptr);
  HF_EXPECTS(input.result->footpoints.size() == input.scan_in_design.size());
  HF_EXPECTS(input.result->weights.empty() ||
             input.result->weights.size() == input.scan_in_design.size());

  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    return make_error(ErrorCode::IoError,
                      dir.string() + ": cannot create the report directory: " + ec.message());
  }
  if (!std::filesystem::is_directory(dir, ec)) {
    return make_error(ErrorCode::IoError, dir.string() + ": exists and is not a directory");
  }

  detail::ReportData data;
  data.input = &input;
  data.view = detail::make_plan_view(*input.design);
  double largest = 0;
  for (std::size_t i = 0; i < data.size(); ++i) {
    const double d = input.result->footpoints[i].signed_distance_mm;
    if (!(data.weight(i) > 0)) {
      ++data.rejected;
    } else if (std::isfinite(d)) {
      largest = std::max(largest, std::abs(d));
    }
  }
  data.scale_limit_mm = detail::nice_ceil(std::max(largest, input.tolerance_mm));
  if (input.summary.is_object() && input.summary.contains("within_tolerance") &&
      input.summary["within_tolerance"].is_boolean()) {
    data.within_tolerance = input.summary["within_tolerance"].get<bool>();
  } else {
    data.within_tolerance = input.result->stats.max_mm <= input.tolerance_mm;
  }
  data.gaps = compute_template_gaps(input);

  // Everything is built first, then written; index.html goes last so that its presence
  // means the report is complete.
  const std::string summary =
      (input.summary.is_null() ? nlohmann::ordered_json::object() : input.summary).dump(2) + "\n";
  const std::pair<const char*, std::string> files[] = {
      {"deviation.svg", detail::deviation_svg(data)},
      {"curvature.svg", detail::curvature_svg(data)},
      {"histogram.svg", detail::histogram_svg(data)},
      {"template_gaps.svg", detail::template_gaps_svg(data)},
      {"template_gaps.csv", template_gaps_csv(data.gaps)},
      {"points.csv", points_csv(data)},
      {"summary.json", summary},
      {"index.html", index_html(data)},
  };
  for (const auto& [name, contents] : files) {
    if (auto written = detail::write_file_atomic(dir / name, contents); !written) {
      return written;
    }
  }
  return {};
}

}  // namespace hullform::io
