# hullformd: the service itself, on the drivers, the cycle library and the parts above.
find_package(spdlog REQUIRED)
add_executable(hullformd
  main.cpp
  plc_interface.cpp
  service.cpp)
target_link_libraries(hullformd PRIVATE hullform::daemon hullform::drivers hullform::config
  hullform::cycle hullform::cycle_report hullform::io spdlog::spdlog CLI11::CLI11)
hf_project_options(hullformd)
