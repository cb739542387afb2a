# hullform-sim: the cell without hardware. The binary composes the controller side (forming,
# geometry) with the plant from simulators/; the plant library itself never sees the planner.
find_package(CLI11 CONFIG QUIET)
add_executable(hullform-sim main.cpp scenario.cpp form_loop.cpp serve.cpp)
target_link_libraries(hullform-sim PRIVATE hullform::geometry hullform::forming hullform::plant
  hullform::io hullform::config hullform::sim_cell hullform::register_map
  nlohmann_json::nlohmann_json)
target_compile_definitions(hullform-sim PRIVATE HULLFORM_REGISTERS_DIR="${HULLFORM_REGISTERS_DIR}")
if(TARGET CLI11::CLI11)
  target_link_libraries(hullform-sim PRIVATE CLI11::CLI11)
endif()
hf_project_options(hullform-sim)
