# The plate plant's own acceptance tests (line-heating.md §5(b)7): fold angle and width loss
# of one pass, cylinder from parallel passes, bowl, saddle, mesh convergence, the §2.2 table,
# scanner statistics, turn-over.
hf_add_test(NAME simulators_plant SRCS plant_test.cpp DEPS hullform::plant)
# The simulated cell on the wire: the real `hullform-sim serve` against libmodbus clients.
if(TARGET hullform-sim)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(LIBMODBUS REQUIRED IMPORTED_TARGET libmodbus)
  hf_add_test(NAME simulators_cell_serve SRCS cell_serve_test.cpp
    DEPS hullform::register_map hullform::sim_cell hullform::io PkgConfig::LIBMODBUS
      nlohmann_json::nlohmann_json)
  target_compile_definitions(test_simulators_cell_serve PRIVATE
    HULLFORM_SIM="$<TARGET_FILE:hullform-sim>"
    HULLFORM_REGISTERS_DIR="${HULLFORM_REGISTERS_DIR}")
  add_dependencies(test_simulators_cell_serve hullform-sim)
  # Foreign peers: mbpoll and Debian's pymodbus (run by Debian's python3) read every register.
  add_test(NAME simulators_foreign_peers
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/foreign_peers.py
      --sim $<TARGET_FILE:hullform-sim> --hullform $<TARGET_FILE:hullform>
      --maps ${HULLFORM_REGISTERS_DIR} --design ${HULLFORM_DATA_DIR}/samples/plate.yaml
      --work ${CMAKE_CURRENT_BINARY_DIR}/foreign-peers)
  set_tests_properties(simulators_foreign_peers PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
