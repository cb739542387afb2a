# hullform-sim: the cell without hardware. The binary drives the loop's iteration (cycle/) with
# the plant from simulators/ (`form`), or serves the plant as the simulated cell (`serve`); the
# plant library itself never sees the planner.
add_executable(hullform-sim main.cpp scenario.cpp plant_setup.cpp form_loop.cpp serve.cpp)
target_link_libraries(hullform-sim PRIVATE hullform::cycle hullform::cycle_report hullform::plant hullform::io
  hullform::config hullform::sim_cell hullform::register_map nlohmann_json::nlohmann_json
  CLI11::CLI11)
target_compile_definitions(hullform-sim PRIVATE HULLFORM_REGISTERS_DIR="${HULLFORM_REGISTERS_DIR}")
hf_project_options(hullform-sim)
