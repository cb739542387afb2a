hf_add_test(NAME tools_cli SRCS cli_test.cpp DEPS hullform::geometry hullform::io nlohmann_json::nlohmann_json)
target_compile_definitions(test_tools_cli PRIVATE HULLFORM_CLI="$<TARGET_FILE:hullform>")
add_dependencies(test_tools_cli hullform)
