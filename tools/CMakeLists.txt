# The command-line tools parse their arguments with CLI11 (Debian's libcli11-dev).
find_package(CLI11 2.1 CONFIG REQUIRED)
add_subdirectory(hullform)
add_subdirectory(hullform-sim)
# hullform-web: the status page and metrics over hullformd's control socket.
add_subdirectory(hullform-web)
