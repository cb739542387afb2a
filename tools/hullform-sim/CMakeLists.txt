# hullform-sim: the cell without hardware. The binary drives the loop's iteration (cycle/) with
# the plant from simulators/; the plant library itself never sees the planner.
add_executable(hullform-sim main.cpp scenario.cpp form_loop.cpp)
target_link_libraries(hullform-sim PRIVATE hullform::cycle hullform::plant
  hullform::io hullform::config nlohmann_json::nlohmann_json CLI11::CLI11)
hf_project_options(hullform-sim)
