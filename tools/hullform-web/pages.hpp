#pragma once
/// \file
/// What hullform-web shows, rendered from the daemon's answers (status, history, report) as
/// they come over the control socket: HTML for people, the Prometheus text format for scrapers.

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace hullform::web {

/// The cell now: state, phase, plate, iteration, the pass with its progress, the last figures,
/// the cycle's iteration table (from `report`, when a cycle is known), links and alarms.
[[nodiscard]] std::string now_fragment(const nlohmann::json& status,
                                       const std::optional<nlohmann::json>& report);

/// What the page shows when the daemon does not answer.
[[nodiscard]] std::string down_fragment(const std::string& why);

/// The whole page around a fragment of `now_fragment`, with the script that refreshes it.
[[nodiscard]] std::string index_page(const std::string& fragment);

/// One cycle's report page; `files_base` is the URL its iteration folders are served under.
[[nodiscard]] std::string report_page(const nlohmann::json& report, const std::string& files_base);

/// The store's cycles as a list of links (from `history`).
[[nodiscard]] std::string history_page(const nlohmann::json& history);

/// The Prometheus text exposition of one status and one history answer; a daemon that did
/// not answer (`status` empty) still gives hullform_daemon_up 0.
[[nodiscard]] std::string metrics_text(const std::optional<nlohmann::json>& status,
                                       const std::optional<nlohmann::json>& history);

}  // namespace hullform::web
