#include "pages.hpp"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string_view>
#include <vector>

#include "hullform/core/html.hpp"
#include "hullform/daemon/packml.hpp"

namespace hullform::web {

namespace {

using nlohmann::json;

std::string number(const json& value, const char* format) {
  if (!value.is_number()) return "-";
  char text[48];
  std::snprintf(text, sizeof text, format, value.get<double>());
  return text;
}

std::string text_of(const json& object, const char* key) {
  if (!object.is_object() || !object.contains(key)) return "";
  const json& v = object[key];
  if (v.is_string()) return v.get<std::string>();
  if (v.is_null()) return "";
  return v.dump();
}

std::string yes_no(const json& value) {
  if (!value.is_boolean()) return "-";
  return value.get<bool>() ? "yes" : "no";
}

std::string cell(const std::string& text) { return "<td>" + html_escaped(text) + "</td>"; }

constexpr std::string_view kStyle = R"(<style>
body{font-family:sans-serif;margin:1.5em;color:#222}
table{border-collapse:collapse;margin:.5em 0}
td,th{border:1px solid #bbb;padding:.2em .6em;text-align:right}
th{background:#eee}
.state{font-size:1.6em;font-weight:bold}
.up{color:#070}.down{color:#b00;font-weight:bold}
.alarm{color:#b00}
progress{width:20em}
</style>)";

std::string head(const std::string& title) {
  return "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>" + html_escaped(title) +
         "</title>" + std::string(kStyle) + "</head><body>\n";
}

// The iteration table of a report: the paper's max / RMS per iteration with the row's detail.
std::string iteration_table(const json& report, const std::string& files_base) {
  std::string out =
      "<table id=\"iterations\"><tr><th>iteration</th><th>max mm</th><th>RMS mm</th>"
      "<th>within tolerance</th><th>passes</th><th>heating min</th><th>turn-over</th>"
      "<th>files</th></tr>\n";
  for (const json& it : report.value("iterations", json::array())) {
    const json row = it.contains("row") ? it["row"] : json::object();
    const std::string n = text_of(it, "iteration");
    out += "<tr class=\"iteration\">" + cell(n) + cell(number(it.value("max_mm", json()), "%.2f")) +
           cell(number(it.value("rms_mm", json()), "%.2f")) +
           cell(yes_no(row.value("within_tolerance", json()))) +
           cell(number(row.value("passes", json()), "%.0f")) +
           cell(number(row.value("heating_min", json()), "%.1f")) +
           cell(row.value("turn_over", false) ? "yes" : "") + "<td>";
    const std::string folder = text_of(it, "artifacts");
    std::error_code ec;
    if (!folder.empty() && !files_base.empty()) {
      std::vector<std::string> names;
      for (const auto& entry : std::filesystem::directory_iterator(folder, ec))
        if (entry.is_regular_file(ec)) names.push_back(entry.path().filename().string());
      std::sort(names.begin(), names.end());
      for (const std::string& name : names) {
        const std::string href = files_base + "iteration-" + n + "/" + name;
        out += "<a href=\"" + html_escaped(href) + "\">" + html_escaped(name) + "</a> ";
      }
    }
    out += "</td></tr>\n";
  }
  return out + "</table>\n";
}

std::string links_table(const json& links) {
  std::string out =
      "<table id=\"links\"><tr><th>link</th><th>state</th><th>endpoint</th><th>requests</th>"
      "<th>errors</th><th>reconnects</th><th>latency p99 ms</th><th>heartbeat</th></tr>\n";
  for (const auto& [name, link] : links.items()) {
    const bool up = link.value("state", "") == "up";
    const std::uint64_t errors = link.value("timeouts", std::uint64_t{0}) +
                                 link.value("transport_errors", std::uint64_t{0}) +
                                 link.value("protocol_errors", std::uint64_t{0}) +
                                 link.value("device_errors", std::uint64_t{0}) +
                                 link.value("exceptions", std::uint64_t{0});
    out += "<tr>" + cell(name) + "<td class=\"" + (up ? "up" : "down") + "\">" +
           html_escaped(link.value("state", "")) + "</td>" + cell(text_of(link, "endpoint")) +
           cell(text_of(link, "requests")) + cell(std::to_string(errors)) +
           cell(text_of(link, "reconnects")) +
           cell(number(link.value("latency_p99_ms", json()), "%.1f")) +
           cell(link.contains("heartbeat_fresh")
                    ? (link["heartbeat_fresh"].get<bool>() ? "fresh" : "stale")
                    : "") +
           "</tr>\n";
  }
  return out + "</table>\n";
}

std::string alarms_list(const json& status) {
  const json alarms = status.value("alarms", json::array());
  if (alarms.empty()) return "<p id=\"alarms\">No active alarm.</p>\n";
  std::string out = "<ul id=\"alarms\">";
  for (const json& a : alarms)
    out += "<li class=\"alarm\">" + html_escaped(a.is_string() ? a.get<std::string>() : a.dump()) +
           "</li>";
  return out + "</ul>\n";
}

std::string label_value(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '\\' || c == '"') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out;
}

struct Metrics {
  std::string text;
  void family(const char* name, const char* type, const char* help) {
    text += std::string("# HELP ") + name + " " + help + "\n# TYPE " + name + " " + type + "\n";
  }
  void sample(const std::string& name, const std::string& labels, double value) {
    char figure[48];
    std::snprintf(figure, sizeof figure, "%.15g", value);
    text += name + (labels.empty() ? "" : "{" + labels + "}") + " " + figure + "\n";
  }
};

double as_number(const json& value) {
  if (value.is_boolean()) return value.get<bool>() ? 1.0 : 0.0;
  return value.is_number() ? value.get<double>() : 0.0;
}

void link_metrics(Metrics& m, const json& links) {
  struct Counter {
    const char* key;
    const char* kind;
  };
  const Counter errors[] = {{"timeouts", "timeout"},
                            {"transport_errors", "transport"},
                            {"protocol_errors", "protocol"},
                            {"device_errors", "device"},
                            {"exceptions", "exception"}};
  m.family("hullform_link_up", "gauge", "1 when the link is up (for the PLC: heartbeat fresh).");
  for (const auto& [name, link] : links.items())
    m.sample("hullform_link_up", "link=\"" + label_value(name) + "\"",
             link.value("state", "") == "up" ? 1 : 0);
  m.family("hullform_link_requests_total", "counter", "Requests on the link.");
  for (const auto& [name, link] : links.items())
    m.sample("hullform_link_requests_total", "link=\"" + label_value(name) + "\"",
             as_number(link.value("requests", json())));
  m.family("hullform_link_errors_total", "counter", "Failed requests on the link, by kind.");
  for (const auto& [name, link] : links.items())
    for (const Counter& c : errors)
      if (link.contains(c.key))
        m.sample("hullform_link_errors_total",
                 "link=\"" + label_value(name) + "\",kind=\"" + c.kind + "\"",
                 as_number(link[c.key]));
  m.family("hullform_link_reconnects_total", "counter", "Reconnections of the link.");
  for (const auto& [name, link] : links.items())
    if (link.contains("reconnects"))
      m.sample("hullform_link_reconnects_total", "link=\"" + label_value(name) + "\"",
               as_number(link["reconnects"]));
  m.family("hullform_link_latency_p99_seconds", "gauge", "99th percentile request latency.");
  for (const auto& [name, link] : links.items())
    if (link.contains("latency_p99_ms") && link["latency_p99_ms"].is_number())
      m.sample("hullform_link_latency_p99_seconds", "link=\"" + label_value(name) + "\"",
               link["latency_p99_ms"].get<double>() / 1000.0);
}

void status_metrics(Metrics& m, const json& s) {
  const std::string state = s.value("state", "");
  m.family("hullform_state", "gauge", "The PackML state: 1 for the state hullformd is in.");
  for (int code = 0; code <= 17; ++code) {
    const std::string name(daemon::name(static_cast<daemon::State>(code)));
    m.sample("hullform_state", "state=\"" + name + "\"", name == state ? 1 : 0);
  }
  m.family("hullform_iteration", "gauge", "The cycle's iteration (0 before the first).");
  m.sample("hullform_iteration", "", as_number(s.value("iteration", json())));
  m.family("hullform_max_iterations", "gauge", "The cycle's iteration budget.");
  m.sample("hullform_max_iterations", "", as_number(s.value("max_iterations", json())));
  m.family("hullform_pass", "gauge", "The job's pass now (k of hullform_passes).");
  m.sample("hullform_pass", "", as_number(s.value("pass", json())));
  m.family("hullform_passes", "gauge", "The job's passes.");
  m.sample("hullform_passes", "", as_number(s.value("passes", json())));
  m.family("hullform_pass_progress_ratio", "gauge", "How far the running pass has heated, 0-1.");
  m.sample("hullform_pass_progress_ratio", "", as_number(s.value("pass_fraction", json())));
  m.family("hullform_within_tolerance", "gauge", "1 when the last compare was within tolerance.");
  m.sample("hullform_within_tolerance", "", as_number(s.value("within_tolerance", json())));
  if (s.value("last_max_mm", json()).is_number()) {
    m.family("hullform_last_max_deviation_mm", "gauge", "The last compare's max deviation.");
    m.sample("hullform_last_max_deviation_mm", "", as_number(s["last_max_mm"]));
  }
  if (s.value("last_rms_mm", json()).is_number()) {
    m.family("hullform_last_rms_deviation_mm", "gauge", "The last compare's RMS deviation.");
    m.sample("hullform_last_rms_deviation_mm", "", as_number(s["last_rms_mm"]));
  }
  // Counters since hullformd started; a daemon that does not report them gets no sample.
  if (s.value("heater_on_s", json()).is_number()) {
    m.family("hullform_heater_on_seconds_total", "counter",
             "Seconds hullformd saw the head's heater on (its heater_on register).");
    m.sample("hullform_heater_on_seconds_total", "", as_number(s["heater_on_s"]));
  }
  if (s.value("store_writes", json()).is_number()) {
    m.family("hullform_store_writes_total", "counter",
             "Write transactions the store committed (each synced to disk).");
    m.sample("hullform_store_writes_total", "", as_number(s["store_writes"]));
  }
  m.family("hullform_alarms_active", "gauge", "Latched alarms.");
  m.sample("hullform_alarms_active", "",
           static_cast<double>(s.value("alarms", json::array()).size()));
  m.family("hullform_alarm_word", "gauge", "plc.yaml's alarm_word, as hullformd latched it.");
  m.sample("hullform_alarm_word", "", as_number(s.value("alarm_word", json())));
  const json links = s.value("links", json::object());
  link_metrics(m, links);
  if (links.contains("plc")) {
    m.family("hullform_plc_heartbeat_fresh", "gauge", "1 while the PLC's heartbeat is fresh.");
    m.sample("hullform_plc_heartbeat_fresh", "",
             as_number(links["plc"].value("heartbeat_fresh", json())));
  }
}

}  // namespace

std::string now_fragment(const json& status, const std::optional<json>& report) {
  const std::string cycle = text_of(status, "cycle_id");
  const std::string phase = text_of(status, "phase");
  std::string out =
      "<p class=\"state\"><span id=\"state\">" + html_escaped(text_of(status, "state")) +
      "</span>" +
      (phase.empty() ? "" : " / <span id=\"phase\">" + html_escaped(phase) + "</span>") +
      "</p>\n<table id=\"cycle\">";
  out += "<tr><th>plate</th>" + cell(text_of(status, "plate_id")) + "</tr>";
  out += "<tr><th>cycle</th><td>" +
         (cycle.empty()
              ? std::string("-")
              : "<a href=\"/cycles/" + html_escaped(cycle) + "\">" + html_escaped(cycle) + "</a>") +
         "</td></tr>";
  out += "<tr><th>iteration</th>" +
         cell(text_of(status, "iteration") + " of at most " + text_of(status, "max_iterations")) +
         "</tr>";
  const double fraction = as_number(status.value("pass_fraction", json()));
  out += "<tr><th>pass</th><td><span id=\"pass\">" + text_of(status, "pass") + " of " +
         text_of(status, "passes") + "</span> <progress id=\"pass-progress\" max=\"1\" value=\"" +
         number(fraction, "%.3f") + "\"></progress> " + number(fraction * 100.0, "%.0f") +
         " %</td></tr>";
  out += "<tr><th>last max / RMS mm</th>" +
         cell(number(status.value("last_max_mm", json()), "%.2f") + " / " +
              number(status.value("last_rms_mm", json()), "%.2f")) +
         "</tr>";
  out += "<tr><th>within tolerance</th>" + cell(yes_no(status.value("within_tolerance", json()))) +
         "</tr>";
  const std::string stop = text_of(status, "stop_reason");
  if (!stop.empty()) out += "<tr><th>stop reason</th>" + cell(stop) + "</tr>";
  const std::string interrupted = text_of(status, "interrupted_cycle");
  if (!interrupted.empty())
    out += "<tr><th>interrupted cycle</th>" + cell(interrupted + " (resume or stop)") + "</tr>";
  out += "</table>\n<h2>Iterations</h2>\n";
  if (report)
    out += iteration_table(*report, "/cycles/" + cycle + "/");
  else
    out += "<p>No cycle yet.</p>\n";
  out += "<h2>Links</h2>\n" + links_table(status.value("links", json::object()));
  out += "<h2>Alarms</h2>\n" + alarms_list(status);
  return out;
}

std::string down_fragment(const std::string& why) {
  return "<p class=\"state down\" id=\"state\">hullformd does not answer</p>\n<p>" +
         html_escaped(why) + "</p>\n";
}

std::string index_page(const std::string& fragment) {
  // Refreshes without a reload: the status once a second, the view again when it changed.
  static constexpr std::string_view kScript = R"(<script>
let last = null;
async function refresh() {
  const now = document.getElementById('now');
  try {
    const r = await fetch('/status.json', {cache: 'no-store'});
    const text = await r.text();
    if (text === last) return;
    last = text;
    const f = await fetch('/now.html', {cache: 'no-store'});
    now.innerHTML = await f.text();
  } catch (e) {
    last = null;
    now.innerHTML = '<p class="state down" id="state">hullform-web does not answer</p>';
  }
}
setInterval(refresh, 1000);
</script>)";
  return head("hullform cell") + "<h1>hullform cell</h1>\n<div id=\"now\">\n" + fragment +
         "</div>\n<p><a href=\"/cycles\">cycles</a> · <a href=\"/metrics\">metrics</a></p>\n" +
         std::string(kScript) + "\n</body></html>\n";
}

std::string report_page(const json& report, const std::string& files_base) {
  const std::string id = text_of(report, "cycle_id");
  std::string out = head("hullform cycle " + id) + "<h1>Cycle " + html_escaped(id) + "</h1>\n";
  out += "<table id=\"cycle\">";
  for (const char* key :
       {"plate_id", "design", "thickness_mm", "started_unix_s", "ended_unix_s", "stop_reason"})
    out += "<tr><th>" + std::string(key) + "</th>" + cell(text_of(report, key)) + "</tr>";
  out += "</table>\n";
  const std::string dir = text_of(report, "artifacts");
  std::error_code ec;
  if (!dir.empty() && std::filesystem::exists(std::filesystem::path(dir) / "index.html", ec))
    out += "<p><a href=\"" + html_escaped(files_base) + "index.html\">The cycle's report</a></p>\n";
  out += "<h2>Iterations</h2>\n" + iteration_table(report, files_base);
  return out +
         "<p><a href=\"/\">the cell now</a> · <a href=\"/cycles\">cycles</a></p>\n</body></html>\n";
}

std::string history_page(const json& history) {
  std::string out = head("hullform cycles") +
                    "<h1>Cycles</h1>\n<table id=\"history\"><tr><th>cycle</th><th>plate</th>"
                    "<th>started</th><th>ended</th><th>stop reason</th></tr>\n";
  for (const json& c : history.value("cycles", json::array())) {
    const std::string id = text_of(c, "cycle_id");
    out += "<tr><td><a href=\"/cycles/" + html_escaped(id) + "\">" + html_escaped(id) +
           "</a></td>" + cell(text_of(c, "plate_id")) + cell(text_of(c, "started_unix_s")) +
           cell(text_of(c, "ended_unix_s")) + cell(text_of(c, "stop_reason")) + "</tr>\n";
  }
  return out + "</table>\n<p><a href=\"/\">the cell now</a></p>\n</body></html>\n";
}

std::string metrics_text(const std::optional<json>& status, const std::optional<json>& history) {
  Metrics m;
  m.family("hullform_daemon_up", "gauge", "1 when hullformd answered on its control socket.");
  m.sample("hullform_daemon_up", "", status ? 1 : 0);
  if (status) status_metrics(m, *status);
  if (history) {
    std::map<std::string, int> by_reason;
    for (const json& c : history->value("cycles", json::array())) {
      const std::string reason = text_of(c, "stop_reason");
      ++by_reason[reason.empty() ? "running" : reason];
    }
    m.family("hullform_cycles", "gauge",
             "Cycles in the store's history, by stop reason (\"running\" when not ended).");
    for (const auto& [reason, count] : by_reason)
      m.sample("hullform_cycles", "stop_reason=\"" + label_value(reason) + "\"", count);
  }
  return m.text;
}

}  // namespace hullform::web
