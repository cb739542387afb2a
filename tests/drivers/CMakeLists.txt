# drivers tests: the register-map codec (no libmodbus), against exact bit patterns and the
# shipped maps.
hf_add_test(NAME drivers_register_map SRCS register_map_test.cpp register_codec_test.cpp
  DEPS hullform::register_map)
target_compile_definitions(test_drivers_register_map PRIVATE
  HULLFORM_REGISTERS_DIR="${HULLFORM_REGISTERS_DIR}")
