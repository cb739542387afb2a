add_executable(hullform main.cpp commands.cpp mapping_commands.cpp plan_command.cpp output.cpp)
target_link_libraries(hullform PRIVATE hullform::geometry hullform::forming hullform::io
  nlohmann_json::nlohmann_json CLI11::CLI11)
hf_project_options(hullform)
