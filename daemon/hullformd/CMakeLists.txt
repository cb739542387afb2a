# hullformd: the service itself, on the drivers, the cycle library and the parts above.
find_package(spdlog REQUIRED)
# sd_notify / sd_watchdog_enabled, and spdlog's systemd sink (sd_journal_send).
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
add_executable(hullformd
  main.cpp
  operations.cpp
  plc_interface.cpp
  service.cpp)
target_link_libraries(hullformd PRIVATE hullform::daemon hullform::drivers hullform::config
  hullform::cycle hullform::cycle_report hullform::io spdlog::spdlog CLI11::CLI11 PkgConfig::SYSTEMD)
hf_project_options(hullformd)
