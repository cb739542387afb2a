# hullform-web's tests, run by Debian's python3: its pages and metrics against a fake control
# socket (seconds), and the status page in headless Chromium while the simulated cell runs a
# cycle (label scenario; skipped, exit 77, where Chromium is missing or cannot run).
add_test(NAME web_pages_and_metrics
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/web_test.py ${CMAKE_BINARY_DIR})
set_tests_properties(web_pages_and_metrics PROPERTIES TIMEOUT 120
  ENVIRONMENT "TMPDIR=${CMAKE_CURRENT_BINARY_DIR}")

add_test(NAME scenario_web_status_page_in_chromium
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.py ${CMAKE_BINARY_DIR}
    ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(scenario_web_status_page_in_chromium PROPERTIES TIMEOUT 600
  LABELS scenario SKIP_RETURN_CODE 77 ENVIRONMENT "TMPDIR=${CMAKE_CURRENT_BINARY_DIR}")
