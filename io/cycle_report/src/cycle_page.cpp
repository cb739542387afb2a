// The cycle's morning report: one HTML page built from the iteration folders the cycle left
// (row.json and job.json each), with the plots drawn as inline SVG so that the page reads the
// same when copied off the cell's computer.

#include "hullform/cycle_report/cycle_page.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "hullform/core/html.hpp"

namespace hullform::cycle_report {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

Error io_error(const fs::path& path, std::string_view what, int err) {
  return Error{ErrorCode::IoError, path.string() + ": cannot " + std::string(what) + ": " +
                                       std::generic_category().message(err)};
}

struct Path2 {
  std::vector<std::pair<double, double>> xy_mm;
  bool bottom = false, shrink = false;
};

struct Iteration {
  int number = 0;
  json row;
  bool has_report = false;
  bool has_job = false;
  std::vector<Path2> passes;
};

std::string fixed(double value, int digits) {
  if (!std::isfinite(value)) return "-";
  char text[48];
  std::snprintf(text, sizeof text, "%.*f", digits, value);
  return text;
}

double number_in(const json& row, const char* key) {
  const auto it = row.find(key);
  return it != row.end() && it->is_number() ? it->get<double>()
                                            : std::numeric_limits<double>::quiet_NaN();
}

std::string utc_text(double unix_s) {
  const std::time_t t = static_cast<std::time_t>(std::floor(unix_s));
  std::tm tm{};
  ::gmtime_r(&t, &tm);
  char text[40];
  std::strftime(text, sizeof text, "%Y-%m-%d %H:%M:%S UTC", &tm);
  return text;
}

Result<json> parsed(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return make_error(ErrorCode::IoError, file.string() + ": cannot open");
  try {
    return json::parse(in);
  } catch (const json::parse_error& e) {
    return make_error(ErrorCode::InvalidInput, file.string() + ": " + e.what());
  }
}

// The passes' plate-frame paths seen from above (x, y); the job file's own reader checks
// what a head needs, the drawing only needs the vertices.
Result<std::vector<Path2>> passes_of(const fs::path& file) {
  auto job = parsed(file);
  if (!job) return tl::unexpected(job.error());
  std::vector<Path2> out;
  const auto passes = job->find("passes");
  if (passes == job->end() || !passes->is_array())
    return make_error(ErrorCode::InvalidInput, file.string() + ": passes: expected an array");
  for (std::size_t i = 0; i < passes->size(); ++i) {
    const json& pass = (*passes)[i];
    const auto path = pass.find("path_plate_mm");
    if (path == pass.end() || !path->is_array())
      return make_error(ErrorCode::InvalidInput, file.string() + ": passes[" + std::to_string(i) +
                                                     "].path_plate_mm: expected an array");
    Path2 p;
    for (const json& v : *path) {
      if (!v.is_array() || v.size() < 2 || !v[0].is_number() || !v[1].is_number())
        return make_error(ErrorCode::InvalidInput, file.string() + ": passes[" + std::to_string(i) +
                                                       "].path_plate_mm: expected [x, y, z]");
      p.xy_mm.emplace_back(v[0].get<double>(), v[1].get<double>());
    }
    p.bottom = pass.value("side", "") == "bottom";
    p.shrink = pass.value("kind", "") == "shrink";
    out.push_back(std::move(p));
  }
  return out;
}

// iteration-K folders in K order (iteration-10 after iteration-9); temporary siblings (hidden)
// and anything else are not iterations.
Result<std::vector<Iteration>> iterations_in(const fs::path& dir) {
  std::vector<Iteration> out;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    constexpr std::string_view kPrefix = "iteration-";
    if (name.rfind(kPrefix, 0) != 0 || !entry.is_directory()) continue;
    char* end = nullptr;
    const long k = std::strtol(name.c_str() + kPrefix.size(), &end, 10);
    if (end == name.c_str() + kPrefix.size() || *end != '\0' || k < 0) continue;
    const fs::path row_file = entry.path() / "row.json";
    if (!fs::exists(row_file)) continue;  // an iteration written by an older cell
    auto row = parsed(row_file);
    if (!row) return tl::unexpected(row.error());
    if (!row->is_object())
      return make_error(ErrorCode::InvalidInput, row_file.string() + ": expected an object");
    Iteration it;
    it.number = static_cast<int>(k);
    it.row = std::move(*row);
    it.has_report = fs::exists(entry.path() / "index.html");
    if (fs::exists(entry.path() / "job.json")) {
      auto passes = passes_of(entry.path() / "job.json");
      if (!passes) return tl::unexpected(passes.error());
      it.has_job = true;
      it.passes = std::move(*passes);
    }
    out.push_back(std::move(it));
  }
  if (ec) return tl::unexpected(io_error(dir, "list the folder", ec.value()));
  std::sort(out.begin(), out.end(),
            [](const Iteration& a, const Iteration& b) { return a.number < b.number; });
  return out;
}

std::string summary_section(const CycleSummary& s) {
  std::string h = "<table class=\"facts\">\n";
  const auto fact = [&h](std::string_view key, const std::string& value) {
    h += "<tr><th>" + std::string(key) + "</th><td>" + value + "</td></tr>\n";
  };
  fact("plate", html_escaped(s.plate_id));
  fact("design", html_escaped(s.design));
  fact("started", utc_text(s.started_unix_s));
  fact("ended", s.ended_unix_s ? utc_text(*s.ended_unix_s) : "not yet");
  if (s.ended_unix_s)
    fact("duration", fixed((*s.ended_unix_s - s.started_unix_s) / 60.0, 1) + " min");
  fact("stop reason", "<strong class=\"stop\">" +
                          html_escaped(s.stop_reason.empty() ? "-" : s.stop_reason) + "</strong>");
  fact("tolerance",
       "max " + fixed(s.tolerance_max_mm, 2) + " mm, RMS " + fixed(s.tolerance_rms_mm, 2) + " mm");
  return h + "</table>\n";
}

// The cell's wall minutes of each recorded iteration: from its scan's record to the next
// scan's, the last one's to the cycle's end; NaN where not known.
std::vector<double> cell_minutes(const std::vector<Iteration>& its, const CycleSummary& s) {
  std::vector<double> out(its.size(), std::numeric_limits<double>::quiet_NaN());
  for (std::size_t i = 0; i < its.size(); ++i) {
    const auto at = [&s](int k) {
      for (const auto& r : s.recorded)
        if (r.iteration == k) return r.unix_s;
      return std::numeric_limits<double>::quiet_NaN();
    };
    const double from = at(its[i].number);
    double to = at(its[i].number + 1);
    if (!std::isfinite(to) && i + 1 == its.size() && s.ended_unix_s) to = *s.ended_unix_s;
    out[i] = (to - from) / 60.0;
  }
  return out;
}

std::string table_section(const std::vector<Iteration>& its, const CycleSummary& s) {
  std::string h =
      "<h2>Table 1: the plate per iteration</h2>\n<table class=\"rows\">\n<tr><th>iter</th>"
      "<th>max mm</th><th>RMS mm</th><th>accepted</th><th>passes</th><th>turn over</th>"
      "<th>heating min</th><th>scan min</th><th>cell min</th><th>compute s</th>"
      "<th>compare</th><th>job</th></tr>\n";
  const std::vector<double> cell = cell_minutes(its, s);
  double heating_total = 0, cell_total = 0;
  for (std::size_t i = 0; i < its.size(); ++i) {
    const Iteration& it = its[i];
    const json& r = it.row;
    const double heating = number_in(r, "heating_min");
    double scan = number_in(r, "scan_min");
    if (scan == 0) scan = std::numeric_limits<double>::quiet_NaN();  // the scanner did not say
    heating_total += std::isfinite(heating) ? heating : 0;
    cell_total += std::isfinite(cell[i]) ? cell[i] : 0;
    const std::string folder = "iteration-" + std::to_string(it.number);
    std::string accepted = "-";
    if (r.value("within_tolerance", false)) {
      accepted = "within (" + html_escaped(r.value("accepted_at", std::string())) + ": max " +
                 fixed(number_in(r, "accepted_max_mm"), 2) + ", RMS " +
                 fixed(number_in(r, "accepted_rms_mm"), 2) + ")";
    }
    h += "<tr><td>" + std::to_string(it.number) + "</td><td>" + fixed(number_in(r, "max_mm"), 2) +
         "</td><td>" + fixed(number_in(r, "rms_mm"), 2) + "</td><td>" + accepted + "</td><td>" +
         fixed(number_in(r, "passes"), 0) + "</td><td>" +
         (r.value("turn_over", false) ? "yes" : "-") + "</td><td>" + fixed(heating, 1) +
         "</td><td>" + fixed(scan, 1) + "</td><td>" + fixed(cell[i], 1) + "</td><td>" +
         fixed(number_in(r, "compute_s"), 2) + "</td><td>" +
         (it.has_report ? "<a href=\"" + folder + "/index.html\">deviation map</a>"
                        : std::string("-")) +
         "</td><td>" +
         (it.has_job ? "<a href=\"" + folder + "/job.json\">job.json</a>" : std::string("-")) +
         "</td></tr>\n";
  }
  h += "<tr class=\"total\"><td>all</td><td></td><td></td><td></td><td></td><td></td><td>" +
       fixed(heating_total, 1) + "</td><td></td><td>" +
       (s.recorded.empty() ? "-" : fixed(cell_total, 1)) +
       "</td><td></td><td></td><td></td></tr>\n";
  return h +
         "</table>\n<p class=\"legend\">heating: the job's passes at their planned "
         "speeds; scan: the gantry's scan; cell: the wall time from this scan's record to "
         "the next one's (the last: to the cycle's end), heating, turn-over and scan "
         "included.</p>\n";
}

// Max and RMS against iteration, the tolerance lines dashed in the same colours.
std::string plot_section(const std::vector<Iteration>& its, const CycleSummary& s) {
  constexpr double kW = 560, kH = 300, kLeft = 56, kRight = 16, kTop = 16, kBottom = 40;
  double top_mm = std::max(s.tolerance_max_mm, s.tolerance_rms_mm);
  for (const Iteration& it : its) {
    for (const char* key : {"max_mm", "rms_mm"}) {
      const double v = number_in(it.row, key);
      if (std::isfinite(v)) top_mm = std::max(top_mm, v);
    }
  }
  top_mm = top_mm > 0 ? top_mm * 1.1 : 1.0;
  const int last = its.empty() ? 1 : std::max(1, its.back().number);
  const auto x_of = [&](double k) { return kLeft + (kW - kLeft - kRight) * k / last; };
  const auto y_of = [&](double mm) { return kTop + (kH - kTop - kBottom) * (1.0 - mm / top_mm); };
  std::string h = "<h2>Max and RMS against iteration</h2>\n<svg class=\"plot\" width=\"" +
                  fixed(kW, 0) + "\" height=\"" + fixed(kH, 0) + "\" viewBox=\"0 0 " +
                  fixed(kW, 0) + " " + fixed(kH, 0) +
                  "\" xmlns=\"http://www.w3.org/2000/svg\" role=\"img\" "
                  "aria-label=\"max and RMS deviation per iteration\">\n";
  h += "<line x1=\"" + fixed(kLeft, 1) + "\" y1=\"" + fixed(y_of(0), 1) + "\" x2=\"" +
       fixed(kW - kRight, 1) + "\" y2=\"" + fixed(y_of(0), 1) + "\" stroke=\"#444\"/>\n";
  h += "<line x1=\"" + fixed(kLeft, 1) + "\" y1=\"" + fixed(kTop, 1) + "\" x2=\"" +
       fixed(kLeft, 1) + "\" y2=\"" + fixed(y_of(0), 1) + "\" stroke=\"#444\"/>\n";
  for (int k = 0; k <= last; ++k) {
    h += "<text x=\"" + fixed(x_of(k), 1) + "\" y=\"" + fixed(kH - kBottom + 16, 1) +
         "\" text-anchor=\"middle\" font-size=\"11\">" + std::to_string(k) + "</text>\n";
  }
  for (int i = 0; i <= 4; ++i) {
    const double mm = top_mm * i / 4.0;
    h += "<text x=\"" + fixed(kLeft - 6, 1) + "\" y=\"" + fixed(y_of(mm) + 4, 1) +
         "\" text-anchor=\"end\" font-size=\"11\">" + fixed(mm, 1) + "</text>\n";
  }
  h += "<text x=\"" + fixed((kLeft + kW - kRight) / 2, 1) + "\" y=\"" + fixed(kH - 6, 1) +
       "\" text-anchor=\"middle\" font-size=\"12\">iteration</text>\n";
  const auto series = [&](const char* key, double tolerance, const char* colour,
                          const char* label) {
    std::string points;
    std::string dots;
    for (const Iteration& it : its) {
      const double v = number_in(it.row, key);
      if (!std::isfinite(v)) continue;
      points += fixed(x_of(it.number), 1) + "," + fixed(y_of(v), 1) + " ";
      dots += "<circle cx=\"" + fixed(x_of(it.number), 1) + "\" cy=\"" + fixed(y_of(v), 1) +
              "\" r=\"3\" fill=\"" + colour + "\"/>\n";
    }
    h += "<polyline class=\"" + std::string(key) + "\" fill=\"none\" stroke=\"" + colour +
         "\" stroke-width=\"2\" points=\"" + points + "\"/>\n" + dots;
    h += "<line class=\"tolerance\" x1=\"" + fixed(kLeft, 1) + "\" y1=\"" +
         fixed(y_of(tolerance), 1) + "\" x2=\"" + fixed(kW - kRight, 1) + "\" y2=\"" +
         fixed(y_of(tolerance), 1) + "\" stroke=\"" + colour +
         "\" stroke-dasharray=\"6 4\"/>\n<text x=\"" + fixed(kW - kRight - 4, 1) + "\" y=\"" +
         fixed(y_of(tolerance) - 4, 1) + "\" text-anchor=\"end\" font-size=\"11\" fill=\"" +
         colour + "\">" + label + " tolerance " + fixed(tolerance, 1) + " mm</text>\n";
  };
  series("max_mm", s.tolerance_max_mm, "#c0392b", "max");
  series("rms_mm", s.tolerance_rms_mm, "#2e6fba", "RMS");
  return h +
         "</svg>\n<p class=\"legend\"><span style=\"color:#c0392b\">&#9632; max</span> "
         "<span style=\"color:#2e6fba\">&#9632; RMS</span>, mm; dashed: the tolerances</p>\n";
}

std::string model_section(const std::vector<Iteration>& its) {
  std::string h =
      "<h2>Process model as calibrated</h2>\n<table class=\"rows\">\n<tr><th>iter</th>"
      "<th>C_theta (model_angle_coefficient)</th><th>change</th>"
      "<th>C_T (model_shrink_coefficient)</th><th>change</th></tr>\n";
  double angle_before = std::numeric_limits<double>::quiet_NaN(), shrink_before = angle_before;
  for (const Iteration& it : its) {
    const double angle = number_in(it.row, "model_angle_coefficient");
    const double shrink = number_in(it.row, "model_shrink_coefficient");
    h += "<tr><td>" + std::to_string(it.number) + "</td><td>" + fixed(angle, 4) + "</td><td>" +
         fixed(angle - angle_before, 4) + "</td><td>" + fixed(shrink, 4) + "</td><td>" +
         fixed(shrink - shrink_before, 4) + "</td></tr>\n";
    angle_before = angle;
    shrink_before = shrink;
  }
  return h + "</table>\n";
}

std::string alarms_section(const CycleSummary& s) {
  std::string h = "<h2>Alarms</h2>\n";
  if (s.alarms.empty()) return h + "<p>No alarm during the cycle.</p>\n";
  h += "<table class=\"rows alarms\">\n<tr><th>time</th><th>alarm</th></tr>\n";
  for (const auto& alarm : s.alarms)
    h += "<tr><td>" + utc_text(alarm.unix_s) + "</td><td>" + html_escaped(alarm.text) +
         "</td></tr>\n";
  return h + "</table>\n";
}

// One job's heating lines in the plate frame, seen from above (plate y up); the frame drawn
// round them is the lines' extent, since a job file carries no outline.
std::string job_drawing(const Iteration& it) {
  double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
  for (const Path2& p : it.passes) {
    for (const auto& [x, y] : p.xy_mm) {
      x0 = std::min(x0, x), x1 = std::max(x1, x);
      y0 = std::min(y0, y), y1 = std::max(y1, y);
    }
  }
  const std::string folder = "iteration-" + std::to_string(it.number);
  std::string h = "<figure><figcaption>iteration " + std::to_string(it.number) + ": " +
                  std::to_string(it.passes.size()) + " passes (<a href=\"" + folder +
                  "/job.json\">job.json</a>)</figcaption>\n";
  if (!std::isfinite(x0)) {
    return h +
           (it.row.value("turn_over", false) ? "<p>no pass: a turn-over only</p>"
                                             : "<p>no pass</p>") +
           "</figure>\n";
  }
  const double margin = std::max(20.0, 0.03 * std::max(x1 - x0, y1 - y0));
  x0 -= margin, y0 -= margin, x1 += margin, y1 += margin;
  constexpr double kWidthPx = 420;
  const double height_px = kWidthPx * (y1 - y0) / std::max(x1 - x0, 1e-9);
  const double stroke = std::max(x1 - x0, y1 - y0) / 250.0;
  h += "<svg class=\"job\" width=\"" + fixed(kWidthPx, 0) + "\" height=\"" +
       fixed(std::min(height_px, 900.0), 0) + "\" viewBox=\"" + fixed(x0, 1) + " " + fixed(-y1, 1) +
       " " + fixed(x1 - x0, 1) + " " + fixed(y1 - y0, 1) +
       "\" preserveAspectRatio=\"xMidYMid meet\" xmlns=\"http://www.w3.org/2000/svg\">\n";
  h += "<rect x=\"" + fixed(x0 + margin / 2, 1) + "\" y=\"" + fixed(-y1 + margin / 2, 1) +
       "\" width=\"" + fixed(x1 - x0 - margin, 1) + "\" height=\"" + fixed(y1 - y0 - margin, 1) +
       "\" fill=\"#f4f1ea\" stroke=\"#999\" stroke-width=\"" + fixed(stroke / 2, 2) + "\"/>\n";
  for (const Path2& p : it.passes) {
    std::string points;
    for (const auto& [x, y] : p.xy_mm) points += fixed(x, 1) + "," + fixed(-y, 1) + " ";
    h += "<polyline class=\"pass\" fill=\"none\" stroke=\"" +
         std::string(p.shrink ? "#d98c1f" : "#c0392b") + "\" stroke-width=\"" + fixed(stroke, 2) +
         "\"" +
         (p.bottom
              ? " stroke-dasharray=\"" + fixed(4 * stroke, 2) + " " + fixed(2 * stroke, 2) + "\""
              : std::string()) +
         " points=\"" + points + "\"/>\n";
  }
  return h + "</svg></figure>\n";
}

std::string jobs_section(const std::vector<Iteration>& its) {
  std::string h =
      "<h2>Heating lines per job</h2>\n<p class=\"legend\">Plate frame, seen from above: "
      "<span style=\"color:#c0392b\">bending</span>, <span style=\"color:#d98c1f\">shrink"
      "</span>; solid on the top face, dashed on the bottom; the shaded frame is the lines' "
      "extent.</p>\n<div class=\"jobs\">\n";
  bool any = false;
  for (const Iteration& it : its) {
    if (!it.has_job) continue;
    h += job_drawing(it);
    any = true;
  }
  if (!any) h += "<p>No job was planned.</p>\n";
  return h + "</div>\n";
}

std::string page_of(const std::vector<Iteration>& its, const CycleSummary& s) {
  const std::string title = "Cycle " + std::to_string(s.cycle_id) + ": plate " +
                            html_escaped(s.plate_id) + " - " +
                            html_escaped(s.stop_reason.empty() ? "open" : s.stop_reason);
  std::string h =
      "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" + title +
      "</title>\n<style>\nbody{font-family:sans-serif;margin:1.5em;color:#222}"
      "table{border-collapse:collapse;margin:.5em 0}th,td{border:1px solid #ccc;padding:.2em "
      ".6em;text-align:right}th{background:#eee}table.facts th,table.facts td{text-align:left}"
      "table.alarms td{text-align:left}.stop{font-size:1.1em}tr.total td{font-weight:bold}"
      ".jobs{display:flex;flex-wrap:wrap;gap:1em}figure{margin:0}.legend{font-size:.9em}\n"
      "</style>\n</head>\n<body>\n<h1>" +
      title + "</h1>\n";
  h += summary_section(s);
  h += table_section(its, s);
  h += plot_section(its, s);
  h += model_section(its);
  h += alarms_section(s);
  h += jobs_section(its);
  return h + "</body>\n</html>\n";
}

// A synced temporary file in the folder renamed over the page, then the folder synced.
Result<void> write_atomically(const fs::path& file, const std::string& text) {
  std::string pattern =
      (file.parent_path() / ("." + file.filename().string() + ".tmp-XXXXXX")).string();
  const int fd = ::mkstemp(pattern.data());
  if (fd < 0) return tl::unexpected(io_error(file.parent_path(), "create a file in it", errno));
  const auto fail = [&](std::string_view what, int err) {
    ::close(fd);
    ::unlink(pattern.c_str());
    return tl::unexpected(io_error(file, what, err));
  };
  const char* p = text.data();
  std::size_t left = text.size();
  while (left > 0) {
    const ssize_t put = ::write(fd, p, left);
    if (put < 0 && errno == EINTR) continue;
    if (put < 0) return fail("write", errno);
    p += put;
    left -= static_cast<std::size_t>(put);
  }
  if (::fchmod(fd, 0644) != 0) return fail("set the mode of", errno);
  if (::fsync(fd) != 0) return fail("sync", errno);
  if (::close(fd) != 0) {
    ::unlink(pattern.c_str());
    return tl::unexpected(io_error(file, "close", errno));
  }
  if (::rename(pattern.c_str(), file.c_str()) != 0) {
    const int err = errno;
    ::unlink(pattern.c_str());
    return tl::unexpected(io_error(file, "rename", err));
  }
  const int dir_fd = ::open(file.parent_path().c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd >= 0) {
    ::fsync(dir_fd);
    ::close(dir_fd);
  }
  return {};
}

}  // namespace

Result<fs::path> write_cycle_page(const fs::path& cycle_dir, const CycleSummary& summary) {
  std::error_code ec;
  if (!fs::is_directory(cycle_dir, ec))
    return make_error(ErrorCode::IoError, cycle_dir.string() + ": not a folder");
  auto its = iterations_in(cycle_dir);
  if (!its) return tl::unexpected(its.error());
  const fs::path page = cycle_dir / "index.html";
  if (auto written = write_atomically(page, page_of(*its, summary)); !written)
    return tl::unexpected(written.error());
  return page;
}

}  // namespace hullform::cycle_report
