// The compare report's SVG figures: deviation map, curvature map, histogram, template gaps.
// Plain SVG 1.1 (no scripts, no external references), so any browser or rsvg opens them.

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "compare_report_detail.hpp"
#include "hullform/core/html.hpp"

namespace hullform::io::detail {

using geometry::BSplineSurface;
using geometry::Vec2;
using geometry::Vec3;

namespace {

constexpr const char* kFont = "DejaVu Sans, Helvetica, Arial, sans-serif";
constexpr std::size_t kMaxDots = 20000;  // larger scans draw every k-th point (all are in the CSV)

std::string num(double x) { return fixed(x, 2); }

/// Digits needed to print multiples of `step` exactly (0.5 -> 1, 2.5 -> 1, 0.25 -> 2).
int tick_decimals(double step) {
  for (int d = 0; d < 6; ++d) {
    const double scaled = step * std::pow(10.0, d);
    if (std::abs(scaled - std::round(scaled)) < 1e-6 * std::max(1.0, scaled)) return d;
  }
  return 6;
}

/// Multiples of step in [lo, hi].
std::vector<double> ticks(double lo, double hi, double step) {
  std::vector<double> out;
  if (!(step > 0)) return out;
  for (double k = std::ceil(lo / step - 1e-9); k * step <= hi + 1e-9 * step; k += 1) {
    out.push_back(k * step);
  }
  return out;
}

/// An SVG document being written.
class Svg {
 public:
  Svg(double width, double height) {
    out_ += "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"" + num(width) +
            "\" height=\"" + num(height) + "\" viewBox=\"0 0 " + num(width) + " " + num(height) +
            "\" font-family=\"" + kFont + "\">\n";
    rect(0, 0, width, height, "#ffffff");
  }
  void raw(std::string_view s) { out_ += s; }
  void rect(double x, double y, double w, double h, std::string_view fill,
            std::string_view extra = {}) {
    out_ += "<rect x=\"" + num(x) + "\" y=\"" + num(y) + "\" width=\"" + num(std::max(w, 0.0)) +
            "\" height=\"" + num(std::max(h, 0.0)) + "\" fill=\"";
    out_ += fill;
    out_ += '"';
    attrs(extra);
    out_ += "/>\n";
  }
  void line(double x1, double y1, double x2, double y2, std::string_view stroke, double width,
            std::string_view extra = {}) {
    out_ += "<line x1=\"" + num(x1) + "\" y1=\"" + num(y1) + "\" x2=\"" + num(x2) + "\" y2=\"" +
            num(y2) + "\" stroke=\"";
    out_ += stroke;
    out_ += "\" stroke-width=\"" + num(width) + '"';
    attrs(extra);
    out_ += "/>\n";
  }
  /// `text` is escaped here.
  void text(double x, double y, std::string_view text, double size,
            std::string_view anchor = "start", std::string_view extra = {}) {
    out_ += "<text x=\"" + num(x) + "\" y=\"" + num(y) + "\" font-size=\"" + num(size) + '"';
    if (anchor != "start") {
      out_ += " text-anchor=\"";
      out_ += anchor;
      out_ += '"';
    }
    attrs(extra);
    out_ += '>';
    out_ += html_escaped(text);
    out_ += "</text>\n";
  }
  void polyline(const std::vector<Vec2>& pts, std::string_view stroke, double width,
                std::string_view extra = {}) {
    if (pts.size() < 2) return;
    out_ += "<polyline fill=\"none\" stroke=\"";
    out_ += stroke;
    out_ += "\" stroke-width=\"" + num(width) + "\" points=\"";
    for (const Vec2& p : pts) out_ += num(p.x()) + "," + num(p.y()) + " ";
    out_.back() = '"';
    attrs(extra);
    out_ += "/>\n";
  }
  void circle(double x, double y, double r, std::string_view fill, std::string_view extra = {}) {
    out_ += "<circle cx=\"" + num(x) + "\" cy=\"" + num(y) + "\" r=\"" + num(r) + "\" fill=\"";
    out_ += fill;
    out_ += '"';
    attrs(extra);
    out_ += "/>\n";
  }
  std::string finish() {
    out_ += "</svg>\n";
    return std::move(out_);
  }

 private:
  void attrs(std::string_view extra) {
    if (extra.empty()) return;
    out_ += ' ';
    out_ += extra;
  }
  std::string out_;
};

/// A title line and a coloured verdict line at the top of a figure.
void title(Svg& svg, double x, const std::string& line1, const std::string& line2,
           const std::string& colour2 = "#333333") {
  svg.text(x, 24, line1, 16, "start", "font-weight=\"bold\" fill=\"#111111\"");
  svg.text(x, 44, line2, 12.5, "start", "fill=\"" + colour2 + "\"");
}

/// A vertical colour bar from +limit (top) to -limit (bottom) with ticks and labels.
template <typename ColourFn>
void colour_legend(Svg& svg, const std::string& id, double x, double y, double height, double limit,
                   ColourFn colour, const std::string& heading, const std::string& unit,
                   const std::string& top_label, const std::string& bottom_label,
                   double marker = 0) {
  constexpr double kBar = 18;
  svg.raw("<defs><linearGradient id=\"" + id + "\" x1=\"0\" y1=\"0\" x2=\"0\" y2=\"1\">\n");
  for (int k = 0; k <= 20; ++k) {
    svg.raw("<stop offset=\"" + fixed(k / 20.0, 3) + "\" stop-color=\"" +
            hex(colour(1.0 - k / 10.0)) + "\"/>\n");
  }
  svg.raw("</linearGradient></defs>\n");
  svg.text(x - 8, y - 38, heading, 12, "start", "font-weight=\"bold\"");
  svg.text(x - 8, y - 23, unit, 11, "start", "fill=\"#444444\"");
  svg.rect(x, y, kBar, height, "url(#" + id + ")", "stroke=\"#555555\" stroke-width=\"0.6\"");
  const double step = nice_step(2 * limit, 8);
  const int decimals = tick_decimals(step);
  for (const double t : ticks(-limit, limit, step)) {
    const double ty = y + (limit - t) / (2 * limit) * height;
    svg.line(x + kBar, ty, x + kBar + 5, ty, "#333333", 0.8);
    svg.text(x + kBar + 8, ty + 4, signed_fixed(t, decimals), 10.5);
  }
  if (marker > 0 && marker <= limit) {
    for (const double t : {marker, -marker}) {
      const double ty = y + (limit - t) / (2 * limit) * height;
      svg.line(x - 5, ty, x + kBar, ty, "#000000", 1.2);
      svg.text(x - 7, ty + 3.5, t > 0 ? "+tol" : "\u2212tol", 9.5, "end", "fill=\"#000000\"");
    }
  }
  svg.text(x + kBar / 2, y - 6, top_label, 10, "middle", "fill=\"#444444\"");
  svg.text(x + kBar / 2, y + height + 13, bottom_label, 10, "middle", "fill=\"#444444\"");
}

// === Plan-view frame shared by the two maps

class PlanFrame {
 public:
  static constexpr double kLeft = 72, kTop = 64, kBottom = 52, kLegend = 170;

  explicit PlanFrame(const PlanView& view) : view_(view) {
    const double w = view.extent.x();
    const double h = view.extent.y();
    pad_ = 0.03 * std::max(w, h);
    const double span_w = w + 2 * pad_;
    const double span_h = h + 2 * pad_;
    scale_ = std::min(660.0 / span_w, 520.0 / span_h);
    plot_w_ = span_w * scale_;
    plot_h_ = span_h * scale_;
    legend_h_ = std::clamp(plot_h_ - 70, 170.0, 320.0);
    width_ = kLeft + plot_w_ + kLegend;
    height_ = std::max(kTop + plot_h_ + kBottom, kTop + 40 + legend_h_ + 110);
  }

  [[nodiscard]] double width() const { return width_; }
  [[nodiscard]] double height() const { return height_; }
  [[nodiscard]] double px_per_mm() const { return scale_; }
  [[nodiscard]] double legend_x() const { return kLeft + plot_w_ + 34; }
  [[nodiscard]] double legend_y() const { return kTop + 48; }
  [[nodiscard]] double legend_h() const { return legend_h_; }
  [[nodiscard]] Vec2 to_px(const Vec2& plan) const {
    return {kLeft + (plan.x() + pad_) * scale_, kTop + plot_h_ - (plan.y() + pad_) * scale_};
  }
  [[nodiscard]] Vec2 to_px(const Vec3& p) const { return to_px(view_.project(p)); }
  [[nodiscard]] bool inside_px(const Vec2& q) const {
    return q.x() >= kLeft && q.x() <= kLeft + plot_w_ && q.y() >= kTop && q.y() <= kTop + plot_h_;
  }

  /// Plot box, ticks in mm and axis labels.
  void axes(Svg& svg) const {
    svg.rect(kLeft, kTop, plot_w_, plot_h_, "none", "stroke=\"#888888\" stroke-width=\"0.8\"");
    const double step = nice_step(std::max(view_.extent.x(), view_.extent.y()), 6);
    const int decimals = tick_decimals(step);
    for (const double t : ticks(-pad_, view_.extent.x() + pad_, step)) {
      const double x = to_px(Vec2(t, 0)).x();
      svg.line(x, kTop + plot_h_, x, kTop + plot_h_ + 5, "#555555", 0.8);
      svg.text(x, kTop + plot_h_ + 17, fixed(t, decimals), 10.5, "middle");
    }
    for (const double t : ticks(-pad_, view_.extent.y() + pad_, step)) {
      const double y = to_px(Vec2(0, t)).y();
      svg.line(kLeft - 5, y, kLeft, y, "#555555", 0.8);
      svg.text(kLeft - 8, y + 3.5, fixed(t, decimals), 10.5, "end");
    }
    svg.text(kLeft + plot_w_ / 2, kTop + plot_h_ + 36, "x (mm), plan view along the design's u",
             11.5, "middle");
    const double cy = kTop + plot_h_ / 2;
    svg.text(20, cy, "y (mm)", 11.5, "middle", "transform=\"rotate(-90 20 " + num(cy) + ")\"");
  }

  /// The design's boundary curves as one closed path.
  void outline(Svg& svg, const BSplineSurface& s) const {
    const geometry::ParamDomain d = s.domain();
    constexpr int kN = 120;
    std::vector<Vec2> pts;
    auto add = [&](double u, double v) { pts.push_back(to_px(s.point(u, v))); };
    for (int k = 0; k < kN; ++k) add(d.u_min + (d.u_max - d.u_min) * k / kN, d.v_min);
    for (int k = 0; k < kN; ++k) add(d.u_max, d.v_min + (d.v_max - d.v_min) * k / kN);
    for (int k = 0; k < kN; ++k) add(d.u_max - (d.u_max - d.u_min) * k / kN, d.v_max);
    for (int k = 0; k <= kN; ++k) add(d.u_min, d.v_max - (d.v_max - d.v_min) * k / kN);
    svg.polyline(pts, "#1a1a1a", 1.5, "stroke-linejoin=\"round\"");
  }

  /// Dashed frame lines u = const with their names.
  void frame_lines(Svg& svg, const BSplineSurface& s, const std::vector<TemplateGap>& gaps) const {
    const geometry::ParamDomain d = s.domain();
    for (const TemplateGap& g : gaps) {
      std::vector<Vec2> pts;
      for (int k = 0; k <= 60; ++k) {
        pts.push_back(to_px(s.point(g.u, d.v_min + (d.v_max - d.v_min) * k / 60.0)));
      }
      svg.polyline(pts, "#333333", 0.9, "stroke-dasharray=\"5 3\"");
      const Vec2 top = pts.front().y() < pts.back().y() ? pts.front() : pts.back();
      svg.text(top.x(), top.y() - 5, "F" + std::to_string(g.line), 10.5, "middle",
               "font-weight=\"bold\" fill=\"#333333\"");
    }
  }

  /// A (u, v) grid of cells as filled quadrilaterals; value(u, v) NaN leaves a cell "no data".
  /// Returns whether any cell had no data.
  template <typename ValueFn, typename ColourFn>
  bool cells(Svg& svg, const BSplineSurface& s, int nu, int nv, ValueFn value,
             ColourFn colour) const {
    const geometry::ParamDomain d = s.domain();
    std::vector<Vec2> node(static_cast<std::size_t>((nu + 1) * (nv + 1)));
    for (int i = 0; i <= nu; ++i) {
      for (int j = 0; j <= nv; ++j) {
        node[static_cast<std::size_t>(i * (nv + 1) + j)] = to_px(s.point(
            d.u_min + (d.u_max - d.u_min) * i / nu, d.v_min + (d.v_max - d.v_min) * j / nv));
      }
    }
    bool missing = false;
    svg.raw("<g stroke-width=\"0.7\" stroke-linejoin=\"round\">\n");
    for (int i = 0; i < nu; ++i) {
      for (int j = 0; j < nv; ++j) {
        const double u = d.u_min + (d.u_max - d.u_min) * (i + 0.5) / nu;
        const double v = d.v_min + (d.v_max - d.v_min) * (j + 0.5) / nv;
        const double x = value(u, v);
        std::string c = "#e6e6e6";
        if (std::isfinite(x)) {
          c = hex(colour(x));
        } else {
          missing = true;
        }
        auto at = [&](int a, int b) { return node[static_cast<std::size_t>(a * (nv + 1) + b)]; };
        const Vec2 q[4] = {at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)};
        std::string poly = "<polygon points=\"";
        for (const Vec2& p : q) poly += num(p.x()) + "," + num(p.y()) + " ";
        poly.back() = '"';
        poly += " fill=\"" + c + "\" stroke=\"" + c + "\"/>\n";
        svg.raw(poly);
      }
    }
    svg.raw("</g>\n");
    return missing;
  }

 private:
  const PlanView& view_;
  double pad_ = 0, scale_ = 1, plot_w_ = 1, plot_h_ = 1, legend_h_ = 200;
  double width_ = 1, height_ = 1;
};

/// Cell counts along u and v for about `total` cells of roughly square shape.
void cell_counts(const BSplineSurface& s, int total, int& nu, int& nv, double& lu, double& lv) {
  const geometry::ParamDomain d = s.domain();
  const double um = 0.5 * (d.u_min + d.u_max);
  const double vm = 0.5 * (d.v_min + d.v_max);
  lu = (s.point(d.u_max, vm) - s.point(d.u_min, vm)).norm();
  lv = (s.point(um, d.v_max) - s.point(um, d.v_min)).norm();
  lu = std::max(lu, 1e-9);
  lv = std::max(lv, 1e-9);
  nu = std::clamp(static_cast<int>(std::lround(std::sqrt(total * lu / lv))), 8, 200);
  nv = std::clamp(static_cast<int>(std::lround(total / static_cast<double>(nu))), 8, 200);
}

/// Inverse-distance interpolation of signed deviation over the footpoints' (u, v), with
/// parameter distances scaled to mm; k nearest points from a bucket grid.
class DeviationField {
 public:
  DeviationField(const ReportData& data, double lu, double lv) {
    const geometry::ParamDomain d = data.input->design->domain();
    u0_ = d.u_min;
    v0_ = d.v_min;
    su_ = lu / std::max(d.u_max - d.u_min, 1e-300);
    sv_ = lv / std::max(d.v_max - d.v_min, 1e-300);
    for (std::size_t i = 0; i < data.size(); ++i) {
      const geometry::Footpoint& f = data.input->result->footpoints[i];
      if (!(data.weight(i) > 0) || !std::isfinite(f.signed_distance_mm) || !std::isfinite(f.u) ||
          !std::isfinite(f.v)) {
        continue;
      }
      pts_.push_back({(f.u - u0_) * su_, (f.v - v0_) * sv_, f.signed_distance_mm});
    }
    if (pts_.empty()) return;
    const double n = static_cast<double>(pts_.size());
    spacing_ = std::sqrt(lu * lv / n);
    radius_ = 4.0 * spacing_;
    const double nb = std::max(1.0, n / 2.0);
    gx_ = std::clamp(static_cast<int>(std::lround(std::sqrt(nb * lu / lv))), 1, 1024);
    gy_ = std::clamp(static_cast<int>(std::lround(nb / gx_)), 1, 1024);
    cw_ = lu / gx_;
    ch_ = lv / gy_;
    buckets_.assign(static_cast<std::size_t>(gx_ * gy_), {});
    for (std::size_t k = 0; k < pts_.size(); ++k) {
      buckets_[bucket(cell_x(pts_[k].x), cell_y(pts_[k].y))].push_back(k);
    }
  }

  [[nodiscard]] double spacing_mm() const { return spacing_; }

  /// NaN when no point lies within 4 point spacings.
  [[nodiscard]] double at(double u, double v) const {
    constexpr std::size_t kK = 10;
    if (pts_.empty()) return std::numeric_limits<double>::quiet_NaN();
    const double x = (u - u0_) * su_;
    const double y = (v - v0_) * sv_;
    const int cx = cell_x(x), cy = cell_y(y);
    std::vector<std::pair<double, std::size_t>> best;  // (d^2, index), sorted, at most kK
    const int rmax = std::max(gx_, gy_);
    for (int r = 0; r <= rmax; ++r) {
      // Everything within ring r is closer than this.
      const double reach = std::max(0.0, (r - 1) * std::min(cw_, ch_));
      if (best.size() == kK && best.back().first <= reach * reach) break;
      if (reach > radius_ && (best.empty() || best.front().first > radius_ * radius_)) break;
      for (int by = cy - r; by <= cy + r; ++by) {
        for (int bx = cx - r; bx <= cx + r; ++bx) {
          if (std::max(std::abs(bx - cx), std::abs(by - cy)) != r) continue;
          if (bx < 0 || by < 0 || bx >= gx_ || by >= gy_) continue;
          for (const std::size_t k : buckets_[bucket(bx, by)]) {
            const double dx = pts_[k].x - x, dy = pts_[k].y - y;
            const double d2 = dx * dx + dy * dy;
            if (best.size() < kK || d2 < best.back().first) {
              best.insert(std::upper_bound(best.begin(), best.end(), std::make_pair(d2, k)),
                          {d2, k});
              if (best.size() > kK) best.pop_back();
            }
          }
        }
      }
    }
    if (best.empty() || best.front().first > radius_ * radius_) {
      return std::numeric_limits<double>::quiet_NaN();
    }
    if (best.front().first < 1e-18) return pts_[best.front().second].value;
    double sw = 0, sv = 0;
    for (const auto& [d2, k] : best) {
      const double w = 1.0 / d2;
      sw += w;
      sv += w * pts_[k].value;
    }
    return sv / sw;
  }

 private:
  struct P {
    double x, y, value;
  };
  [[nodiscard]] int cell_x(double x) const {
    return std::clamp(static_cast<int>(std::floor(x / cw_)), 0, gx_ - 1);
  }
  [[nodiscard]] int cell_y(double y) const {
    return std::clamp(static_cast<int>(std::floor(y / ch_)), 0, gy_ - 1);
  }
  [[nodiscard]] std::size_t bucket(int bx, int by) const {
    return static_cast<std::size_t>(by) * static_cast<std::size_t>(gx_) +
           static_cast<std::size_t>(bx);
  }

  double u0_ = 0, v0_ = 0, su_ = 1, sv_ = 1;
  double spacing_ = 1, radius_ = 1, cw_ = 1, ch_ = 1;
  int gx_ = 1, gy_ = 1;
  std::vector<P> pts_;
  std::vector<std::vector<std::size_t>> buckets_;
};

/// An "x" marker centred at q with half-size h.
std::string cross_path(const Vec2& q, double h) {
  return "<path d=\"M" + num(q.x() - h) + " " + num(q.y() - h) + "L" + num(q.x() + h) + " " +
         num(q.y() + h) + "M" + num(q.x() - h) + " " + num(q.y() + h) + "L" + num(q.x() + h) + " " +
         num(q.y() - h) + "\"/>\n";
}

std::string name_or(const std::string& name, const char* fallback) {
  return name.empty() ? fallback : name;
}

}  // namespace

// === deviation.svg

std::string deviation_svg(const ReportData& data) {
  const CompareReportInput& in = *data.input;
  const BSplineSurface& s = *in.design;
  const geometry::DeviationStats& st = in.result->stats;
  const PlanFrame frame(data.view);
  Svg svg(frame.width(), frame.height());
  const double limit = data.scale_limit_mm;
  auto colour = [&](double d) { return deviation_colour(d / limit); };

  title(svg, PlanFrame::kLeft,
        "Signed deviation: " + name_or(in.scan_name, "scan") + " vs " +
            name_or(in.design_name, "design"),
        "max " + fixed(st.max_mm, 2) + " mm \u00b7 RMS " + fixed(st.rms_mm, 2) + " mm \u00b7 " +
            std::to_string(data.size()) + " points \u00b7 tolerance \u00b1" +
            fixed(in.tolerance_mm, 1) +
            " mm: " + (data.within_tolerance ? "WITHIN TOLERANCE" : "NOT WITHIN TOLERANCE"),
        data.within_tolerance ? "#1a7f37" : "#c62828");

  int nu = 0, nv = 0;
  double lu = 1, lv = 1;
  cell_counts(s, 4800, nu, nv, lu, lv);
  const DeviationField field(data, lu, lv);
  const bool missing = frame.cells(
      svg, s, nu, nv, [&](double u, double v) { return field.at(u, v); }, colour);
  frame.outline(svg, s);
  frame.frame_lines(svg, s, data.gaps);

  // Dots: kept points coloured, rejected points as grey rings.
  const double r = std::clamp(0.3 * field.spacing_mm() * frame.px_per_mm(), 1.0, 3.2);
  const std::size_t stride = std::max<std::size_t>(1, (data.size() + kMaxDots - 1) / kMaxDots);
  std::size_t i_max = data.size(), i_min = data.size();
  svg.raw("<g stroke=\"#000000\" stroke-opacity=\"0.3\" stroke-width=\"0.35\">\n");
  for (std::size_t i = 0; i < data.size(); ++i) {
    const double d = in.result->footpoints[i].signed_distance_mm;
    if (!(data.weight(i) > 0) || !std::isfinite(d)) continue;
    if (i_max == data.size() || d > in.result->footpoints[i_max].signed_distance_mm) i_max = i;
    if (i_min == data.size() || d < in.result->footpoints[i_min].signed_distance_mm) i_min = i;
    if (i % stride != 0) continue;
    const Vec2 q = frame.to_px(in.scan_in_design[i]);
    svg.circle(q.x(), q.y(), r, hex(colour(d)));
  }
  // Rejected points: grey crosses (no fill, no colour: they are not part of the plate).
  const double c = r + 1.2;
  svg.raw("</g>\n<g fill=\"none\" stroke=\"#4d4d4d\" stroke-width=\"1.1\">\n");
  for (std::size_t i = 0; i < data.size(); ++i) {
    if (data.weight(i) > 0 || i % stride != 0) continue;
    const Vec2 q = frame.to_px(in.scan_in_design[i]);
    if (!std::isfinite(q.x()) || !std::isfinite(q.y())) continue;
    svg.raw(cross_path(q, c));
  }
  svg.raw("</g>\n");

  // The extremes, marked and labelled.
  for (const std::size_t i : {i_max, i_min}) {
    if (i == data.size()) continue;
    const double d = in.result->footpoints[i].signed_distance_mm;
    const Vec2 q = frame.to_px(in.scan_in_design[i]);
    svg.circle(q.x(), q.y(), r + 2.5, "none", "stroke=\"#000000\" stroke-width=\"1.4\"");
    const bool left = q.x() > PlanFrame::kLeft + 0.75 * (frame.legend_x() - 34 - PlanFrame::kLeft);
    svg.text(q.x() + (left ? -(r + 5) : r + 5), q.y() - 4, signed_fixed(d, 2) + " mm", 10.5,
             left ? "end" : "start",
             "font-weight=\"bold\" stroke=\"#ffffff\" stroke-width=\"2.5\" "
             "paint-order=\"stroke\" fill=\"#000000\"");
  }
  frame.axes(svg);

  const double lx = frame.legend_x(), ly = frame.legend_y(), lh = frame.legend_h();
  colour_legend(svg, "devscale", lx, ly, lh, limit, deviation_colour, "Signed deviation", "mm",
                "above", "below", in.tolerance_mm);
  double y = ly + lh + 36;
  svg.raw("<g fill=\"none\" stroke=\"#4d4d4d\" stroke-width=\"1.1\">" +
          cross_path(Vec2(lx + 9, y - 4), c) + "</g>\n");
  svg.text(lx + 20, y, "rejected (" + std::to_string(data.rejected) + ")", 10.5);
  y += 18;
  svg.circle(lx + 9, y - 4, r + 2.5, "none", "stroke=\"#000000\" stroke-width=\"1.4\"");
  svg.text(lx + 20, y, "max / min", 10.5);
  if (missing) {
    y += 18;
    svg.rect(lx + 3, y - 10, 12, 10, "#e6e6e6", "stroke=\"#999999\" stroke-width=\"0.5\"");
    svg.text(lx + 20, y, "no points near", 10.5);
  }
  if (stride > 1) {
    y += 18;
    svg.text(lx, y, "dots: every " + std::to_string(stride) + "th point", 9.5, "start",
             "fill=\"#555555\"");
  }
  return svg.finish();
}

// === curvature.svg

std::string curvature_svg(const ReportData& data) {
  const CompareReportInput& in = *data.input;
  const BSplineSurface& s = *in.design;
  const PlanFrame frame(data.view);
  Svg svg(frame.width(), frame.height());

  int nu = 0, nv = 0;
  double lu = 1, lv = 1;
  cell_counts(s, 4800, nu, nv, lu, lv);
  // K in 1/m^2 at the cell centres, for the scale first.
  const geometry::ParamDomain d = s.domain();
  std::vector<double> k_grid(static_cast<std::size_t>(nu * nv));
  double k_lo = std::numeric_limits<double>::infinity(), k_hi = -k_lo;
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      const double u = d.u_min + (d.u_max - d.u_min) * (i + 0.5) / nu;
      const double v = d.v_min + (d.v_max - d.v_min) * (j + 0.5) / nv;
      const double k = s.curvatures(u, v).gaussian_per_mm2 * 1e6;
      k_grid[static_cast<std::size_t>(i * nv + j)] = k;
      if (std::isfinite(k)) {
        k_lo = std::min(k_lo, k);
        k_hi = std::max(k_hi, k);
      }
    }
  }
  if (!std::isfinite(k_lo)) k_lo = k_hi = 0;
  const double largest = std::max(std::abs(k_lo), std::abs(k_hi));
  const double limit = largest > 1e-9 ? nice_ceil(largest) : 1.0;
  const int decimals = std::clamp(2 - static_cast<int>(std::floor(std::log10(limit))), 0, 6);

  title(svg, PlanFrame::kLeft,
        "Gaussian curvature of the design: " + name_or(in.design_name, "design"),
        "K from " + signed_fixed(k_lo, decimals) + " to " + signed_fixed(k_hi, decimals) +
            " 1/m\u00b2 \u00b7 orange: elliptic (K > 0) \u00b7 purple: hyperbolic (K < 0)");
  auto cell_value = [&](double u, double v) {
    const int i = std::clamp(static_cast<int>((u - d.u_min) / (d.u_max - d.u_min) * nu), 0, nu - 1);
    const int j = std::clamp(static_cast<int>((v - d.v_min) / (d.v_max - d.v_min) * nv), 0, nv - 1);
    return k_grid[static_cast<std::size_t>(i * nv + j)];
  };
  frame.cells(svg, s, nu, nv, cell_value, [&](double k) { return curvature_colour(k / limit); });
  // Zero-curvature (parabolic) lines are where the colour turns white; the outline frames it.
  frame.outline(svg, s);
  frame.axes(svg);
  colour_legend(svg, "kscale", frame.legend_x(), frame.legend_y(), frame.legend_h(), limit,
                curvature_colour, "Gaussian curvature", "K (1/m\u00b2)", "elliptic", "hyperbolic");
  return svg.finish();
}

// === histogram.svg

std::string histogram_svg(const ReportData& data) {
  const CompareReportInput& in = *data.input;
  constexpr double kLeft = 72, kTop = 64, kW = 640, kH = 290;
  Svg svg(kLeft + kW + 40, kTop + kH + 60);
  const double limit = data.scale_limit_mm;
  const double width = nice_step(2 * limit, 30);
  const int bins = std::max(1, static_cast<int>(std::ceil(2 * limit / width - 1e-9)));
  const double lo = -0.5 * bins * width;
  std::vector<std::size_t> kept(static_cast<std::size_t>(bins)), rejected(kept.size());
  std::size_t outside = 0, kept_count = 0;
  double sum = 0, sum2 = 0;
  for (std::size_t i = 0; i < data.size(); ++i) {
    const double d = in.result->footpoints[i].signed_distance_mm;
    if (!std::isfinite(d)) continue;
    const double x = (d - lo) / width;
    const bool keep = data.weight(i) > 0;
    if (x < 0 || x > bins) {
      ++outside;
      continue;
    }
    const auto b = static_cast<std::size_t>(std::min(static_cast<int>(x), bins - 1));
    (keep ? kept : rejected)[b] += 1;
    if (keep) {
      ++kept_count;
      sum += d;
      sum2 += d * d;
    }
  }
  std::size_t top = 1;
  for (std::size_t b = 0; b < kept.size(); ++b) top = std::max(top, kept[b] + rejected[b]);
  const double ystep = std::max(1.0, nice_step(static_cast<double>(top), 5));
  const double ymax = std::ceil(static_cast<double>(top) * 1.05 / ystep) * ystep;
  auto px = [&](double d) { return kLeft + (d - lo) / (bins * width) * kW; };
  auto py = [&](double c) { return kTop + kH - c / ymax * kH; };

  const double mean = kept_count ? sum / static_cast<double>(kept_count) : 0.0;
  const double rms = kept_count ? std::sqrt(sum2 / static_cast<double>(kept_count)) : 0.0;
  title(svg, kLeft, "Signed deviation histogram: " + name_or(in.scan_name, "scan"),
        std::to_string(kept_count) + " kept points \u00b7 mean " + signed_fixed(mean, 2) +
            " mm \u00b7 RMS " + fixed(rms, 2) + " mm \u00b7 bin " +
            fixed(width, tick_decimals(width)) + " mm" +
            (data.rejected ? " \u00b7 " + std::to_string(data.rejected) + " rejected (grey)" : ""));

  for (const double t : ticks(0, ymax, ystep)) {
    svg.line(kLeft, py(t), kLeft + kW, py(t), "#e8e8e8", 0.8);
    svg.text(kLeft - 8, py(t) + 3.5, fixed(t, 0), 10.5, "end");
  }
  for (int b = 0; b < bins; ++b) {
    const double x0 = px(lo + b * width), x1 = px(lo + (b + 1) * width);
    const double c = lo + (b + 0.5) * width;
    const auto k = static_cast<double>(kept[static_cast<std::size_t>(b)]);
    const auto rj = static_cast<double>(rejected[static_cast<std::size_t>(b)]);
    if (k > 0) {
      svg.rect(x0, py(k), x1 - x0, py(0) - py(k), hex(deviation_colour(c / limit)),
               "stroke=\"#444444\" stroke-width=\"0.5\"");
    }
    if (rj > 0) {
      svg.rect(x0, py(k + rj), x1 - x0, py(k) - py(k + rj), "#b0b0b0",
               "stroke=\"#444444\" stroke-width=\"0.5\"");
    }
  }
  svg.rect(kLeft, kTop, kW, kH, "none", "stroke=\"#888888\" stroke-width=\"0.8\"");
  const double xstep = nice_step(bins * width, 10);
  const int xdec = tick_decimals(xstep);
  for (const double t : ticks(lo, -lo, xstep)) {
    svg.line(px(t), kTop + kH, px(t), kTop + kH + 5, "#555555", 0.8);
    svg.text(px(t), kTop + kH + 17, signed_fixed(t, xdec), 10.5, "middle");
  }
  svg.line(px(0), kTop, px(0), kTop + kH, "#333333", 0.8);
  if (in.tolerance_mm > 0 && in.tolerance_mm <= -lo) {
    for (const double t : {-in.tolerance_mm, in.tolerance_mm}) {
      svg.line(px(t), kTop, px(t), kTop + kH, "#c62828", 1.4, "stroke-dasharray=\"6 3\"");
      svg.text(px(t) + (t > 0 ? -4 : 4), kTop + 14,
               (t > 0 ? "+" : "\u2212") + std::string("tolerance ") + fixed(in.tolerance_mm, 1),
               10.5, t > 0 ? "end" : "start", "fill=\"#c62828\"");
    }
  }
  if (outside > 0) {
    svg.text(kLeft + kW, kTop - 6,
             std::to_string(outside) + " rejected point(s) beyond \u00b1" + fixed(-lo, 1) +
                 " mm not drawn",
             10, "end", "fill=\"#555555\"");
  }
  svg.text(kLeft + kW / 2, kTop + kH + 38, "signed deviation (mm): \u2212 below design, + above",
           11.5, "middle");
  const double cy = kTop + kH / 2;
  svg.text(20, cy, "points", 11.5, "middle", "transform=\"rotate(-90 20 " + num(cy) + ")\"");
  return svg.finish();
}

// === template_gaps.svg

std::string template_gaps_svg(const ReportData& data) {
  const CompareReportInput& in = *data.input;
  const std::vector<TemplateGap>& gaps = data.gaps;
  constexpr double kLeft = 72, kTop = 64, kW = 540, kPanel = 96, kGap = 22, kText = 300;
  const double n = static_cast<double>(std::max<std::size_t>(gaps.size(), 1));
  Svg svg(kLeft + kW + kText, kTop + n * (kPanel + kGap) + 40);

  double length = 1, largest = 0;
  for (const TemplateGap& g : gaps) {
    length = std::max(length, g.length_mm);
    if (g.points) largest = std::max(largest, std::abs(g.max_gap_mm));
  }
  const double ylim = std::max(6.0, nice_ceil(1.1 * largest));
  std::size_t out = 0;
  for (const TemplateGap& g : gaps) out += g.verdict == TemplateVerdict::OutOfLimit ? 1 : 0;
  title(svg, kLeft, "Virtual templates at the frame lines: " + name_or(in.scan_name, "scan"),
        std::to_string(gaps.size()) +
            " lines \u00b7 JSQS: \u00b12.5 mm standard (green), \u00b15 mm limit (amber) \u00b7 " +
            (out ? std::to_string(out) + " out of limit" : std::string("none out of limit")),
        out ? "#c62828" : "#1a7f37");
  if (gaps.empty()) {
    svg.text(kLeft, kTop + 40, "no frame lines", 13);
    return svg.finish();
  }

  const double xstep = nice_step(length, 8);
  const int xdec = tick_decimals(xstep);
  const double ystep = nice_step(2 * ylim, 4);
  for (std::size_t k = 0; k < gaps.size(); ++k) {
    const TemplateGap& g = gaps[k];
    const double top = kTop + static_cast<double>(k) * (kPanel + kGap);
    auto px = [&](double mm) { return kLeft + mm / length * kW; };
    auto py = [&](double dev) {
      return top + kPanel / 2 - std::clamp(dev, -ylim, ylim) / ylim * (kPanel / 2);
    };
    svg.rect(kLeft, py(kJsqsLimitMm), kW, py(-kJsqsLimitMm) - py(kJsqsLimitMm), "#fdebc8");
    svg.rect(kLeft, py(kJsqsStandardMm), kW, py(-kJsqsStandardMm) - py(kJsqsStandardMm), "#d9efd5");
    svg.line(kLeft, py(0), kLeft + kW, py(0), "#555555", 0.7);
    svg.rect(kLeft, top, kW, kPanel, "none", "stroke=\"#888888\" stroke-width=\"0.8\"");
    for (const double t : ticks(-ylim, ylim, ystep)) {
      svg.line(kLeft - 4, py(t), kLeft, py(t), "#555555", 0.8);
      svg.text(kLeft - 7, py(t) + 3.5, signed_fixed(t, tick_decimals(ystep)), 9.5, "end");
    }
    for (const double t : ticks(0, length, xstep)) {
      svg.line(px(t), top + kPanel, px(t), top + kPanel + 4, "#555555", 0.8);
      if (k + 1 == gaps.size()) {
        svg.text(px(t), top + kPanel + 15, fixed(t, xdec), 10, "middle");
      }
    }
    // Points, then the mean per ~1/80 of the length as the profile line.
    const std::size_t stride = std::max<std::size_t>(1, g.profile.size() / 4000);
    svg.raw("<g fill=\"#555555\" fill-opacity=\"0.55\">\n");
    for (std::size_t i = 0; i < g.profile.size(); i += stride) {
      svg.raw("<circle cx=\"" + num(px(g.profile[i].x())) + "\" cy=\"" + num(py(g.profile[i].y())) +
              "\" r=\"1.3\"/>\n");
    }
    svg.raw("</g>\n");
    std::vector<Vec2> line;
    const double bin = length / 80.0;
    for (std::size_t i = 0; i < g.profile.size();) {
      const double b = std::floor(g.profile[i].x() / bin);
      double sx = 0, sy = 0;
      std::size_t m = 0;
      for (; i < g.profile.size() && std::floor(g.profile[i].x() / bin) == b; ++i, ++m) {
        sx += g.profile[i].x();
        sy += g.profile[i].y();
      }
      line.emplace_back(px(sx / static_cast<double>(m)), py(sy / static_cast<double>(m)));
    }
    svg.polyline(line, "#1f4e9c", 1.4, "stroke-linejoin=\"round\"");
    if (g.points) {
      svg.circle(px(g.at_mm), py(g.max_gap_mm), 3.5, "none",
                 "stroke=\"#c62828\" stroke-width=\"1.5\"");
    }

    const double tx = kLeft + kW + 16;
    svg.text(tx, top + 16,
             "F" + std::to_string(g.line) + "  u = " + fixed(g.u_normalised, 3) + "  (" +
                 fixed(g.position_mm, 1) + " mm)",
             11.5, "start", "font-weight=\"bold\"");
    svg.text(tx, top + 34,
             std::to_string(g.points) + " points within \u00b1" + fixed(g.band_mm, 1) +
                 " mm of the line",
             10.5, "start", "fill=\"#444444\"");
    if (g.points) {
      svg.text(
          tx, top + 52,
          "largest gap " + signed_fixed(g.max_gap_mm, 2) + " mm at " + fixed(g.at_mm, 1) + " mm",
          10.5);
    }
    const char* colour = g.verdict == TemplateVerdict::WithinStandard ? "#1a7f37"
                         : g.verdict == TemplateVerdict::WithinLimit  ? "#b26b00"
                         : g.verdict == TemplateVerdict::OutOfLimit   ? "#c62828"
                                                                      : "#777777";
    const char* words = g.verdict == TemplateVerdict::WithinStandard ? "within standard"
                        : g.verdict == TemplateVerdict::WithinLimit  ? "within limit"
                        : g.verdict == TemplateVerdict::OutOfLimit   ? "OUT OF LIMIT"
                                                                     : "no data";
    svg.text(tx, top + 70, words, 11.5, "start",
             std::string("font-weight=\"bold\" fill=\"") + colour + "\"");
  }
  const double bottom = kTop + n * (kPanel + kGap) - kGap;
  svg.text(kLeft + kW / 2, bottom + 32, "position along the line from the v_min edge (mm)", 11.5,
           "middle");
  const double cy = kTop + (bottom - kTop) / 2;
  svg.text(16, cy, "signed deviation (mm)", 11.5, "middle",
           "transform=\"rotate(-90 16 " + num(cy) + ")\"");
  return svg.finish();
}

}  // namespace hullform::io::detail
