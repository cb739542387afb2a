# config tests: the typed YAML reading every reader shares.
hf_add_test(NAME config_yaml SRCS yaml_test.cpp text_test.cpp DEPS hullform::config)
