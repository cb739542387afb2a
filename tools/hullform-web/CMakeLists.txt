# hullform-web: the status page and Prometheus metrics, a process of its own beside hullformd
# (a web server is no part of the control daemon); it reads the daemon through the control
# socket only. Boost.Beast is header-only (libboost-dev).
find_package(Boost 1.74 REQUIRED)
add_executable(hullform-web main.cpp pages.cpp)
target_link_libraries(hullform-web PRIVATE hullform::daemon Boost::headers
  nlohmann_json::nlohmann_json CLI11::CLI11 Threads::Threads)
hf_project_options(hullform-web)
