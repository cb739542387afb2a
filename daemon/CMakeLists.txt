# hullform_daemon: the pieces of hullformd that need no device — the cycle's PackML state
# machine, the durable store (SQLite), the settling of passes after a crash and the control
# socket (Boost.Asio). The service itself builds on them and the drivers.
find_package(PkgConfig REQUIRED)
pkg_check_modules(SQLITE3 REQUIRED IMPORTED_TARGET GLOBAL sqlite3)
# Boost.Asio is header-only; Boost::headers carries its include path.
find_package(Boost 1.74 REQUIRED)

hf_add_library(NAME daemon
  SRCS
    src/control_server.cpp
    src/packml.cpp
    src/reconcile.cpp
    src/store.cpp
  PUBLIC_DEPS hullform::core Boost::headers nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE_DEPS PkgConfig::SQLITE3)

# hullformctl: the operator's command line over the control socket.
find_package(CLI11 2.1 CONFIG REQUIRED)
add_executable(hullformctl hullformctl/main.cpp)
target_link_libraries(hullformctl PRIVATE hullform::daemon CLI11::CLI11)
hf_project_options(hullformctl)

add_subdirectory(hullformd)
