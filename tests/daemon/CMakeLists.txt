# The daemon's state machine against the PackML transition rules; its store (every pass move,
# the refusals, what a kill -9 in the middle of writing leaves behind); the settling of passes
# by what the head reports; the control socket.
hf_add_test(NAME daemon_packml SRCS packml_test.cpp DEPS hullform::daemon)
hf_add_test(NAME daemon_store SRCS store_test.cpp DEPS hullform::daemon PkgConfig::SQLITE3 nlohmann_json::nlohmann_json
  hullform::process_support)
hf_add_test(NAME daemon_reconcile SRCS reconcile_test.cpp DEPS hullform::daemon
  hullform::process_support)
hf_add_test(NAME daemon_control_server SRCS control_server_test.cpp DEPS hullform::daemon)
# hullformctl, the real binary, against a control server whose handler records what it asked.
hf_add_test(NAME daemon_hullformctl SRCS hullformctl_test.cpp DEPS hullform::daemon
  hullform::process_support)
target_compile_definitions(test_daemon_hullformctl PRIVATE HULLFORMCTL="$<TARGET_FILE:hullformctl>")
add_dependencies(test_daemon_hullformctl hullformctl)
