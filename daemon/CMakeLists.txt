# hullform_daemon: the pieces of hullformd that need no device — the cycle's PackML state
# machine and the durable store (SQLite). The service itself builds on them and the drivers.
find_package(PkgConfig REQUIRED)
pkg_check_modules(SQLITE3 REQUIRED IMPORTED_TARGET GLOBAL sqlite3)

hf_add_library(NAME daemon
  SRCS
    src/packml.cpp
    src/reconcile.cpp
    src/store.cpp
  PUBLIC_DEPS hullform::core
  PRIVATE_DEPS PkgConfig::SQLITE3 nlohmann_json::nlohmann_json)
