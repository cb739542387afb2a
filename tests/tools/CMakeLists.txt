hf_add_test(NAME tools_cli SRCS cli_test.cpp DEPS hullform::geometry hullform::io nlohmann_json::nlohmann_json
  hullform::process_support)
target_compile_definitions(test_tools_cli PRIVATE HULLFORM_CLI="$<TARGET_FILE:hullform>")
add_dependencies(test_tools_cli hullform)
hf_add_test(NAME tools_sim_cli SRCS sim_cli_test.cpp DEPS nlohmann_json::nlohmann_json
  hullform::process_support)
target_compile_definitions(test_tools_sim_cli PRIVATE HULLFORM_SIM="$<TARGET_FILE:hullform-sim>")
add_dependencies(test_tools_sim_cli hullform-sim)
# The README's register tables are what `hullform registers --markdown` makes of the map files.
add_test(NAME tools_registers_readme COMMAND ${PROJECT_SOURCE_DIR}/scripts/registers-readme --check)
set_tests_properties(tools_registers_readme PROPERTIES ENVIRONMENT "HULLFORM=$<TARGET_FILE:hullform>")
