# config tests: the typed YAML reading every reader shares.
hf_add_test(NAME config_yaml SRCS yaml_test.cpp text_test.cpp DEPS hullform::config)
# The cell configuration (config/examples, --set overrides, the plate files of scenarios/designs).
hf_add_test(NAME config_cell SRCS cell_config_test.cpp DEPS hullform::config)
target_compile_definitions(test_config_cell PRIVATE
  HULLFORM_REGISTERS_DIR="${HULLFORM_REGISTERS_DIR}"
  HULLFORM_CONFIG_DIR="${CMAKE_SOURCE_DIR}/config"
  HULLFORM_SCENARIOS_DIR="${CMAKE_SOURCE_DIR}/scenarios")
