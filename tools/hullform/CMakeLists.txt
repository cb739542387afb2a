add_executable(hullform main.cpp commands.cpp mapping_commands.cpp plan_command.cpp output.cpp
  registers_command.cpp device_command.cpp)
target_link_libraries(hullform PRIVATE hullform::geometry hullform::forming hullform::io
  hullform::register_map hullform::drivers hullform::config nlohmann_json::nlohmann_json CLI11::CLI11)
hf_project_options(hullform)
