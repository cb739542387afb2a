# drivers tests: the register-map codec (no libmodbus), against exact bit patterns and the
# shipped maps.
hf_add_test(NAME drivers_register_map SRCS register_map_test.cpp register_codec_test.cpp
  DEPS hullform::register_map)
target_compile_definitions(test_drivers_register_map PRIVATE
  HULLFORM_REGISTERS_DIR="${HULLFORM_REGISTERS_DIR}")
# The peer of the link tests: the hullform-sim of this build, or one built elsewhere (the
# ThreadSanitizer build makes only the drivers and their tests).
if(TARGET hullform-sim)
  set(HULLFORM_TEST_SIM "$<TARGET_FILE:hullform-sim>")
elseif(HULLFORM_SIM_BINARY)
  set(HULLFORM_TEST_SIM "${HULLFORM_SIM_BINARY}")
endif()
# The link layer and the devices against the real `hullform-sim serve`.
if(HULLFORM_TEST_SIM)
  hf_add_test(NAME drivers_link SRCS link_test.cpp
    DEPS hullform::drivers nlohmann_json::nlohmann_json)
  target_compile_definitions(test_drivers_link PRIVATE
    HULLFORM_SIM="${HULLFORM_TEST_SIM}"
    HULLFORM_REGISTERS_DIR="${HULLFORM_REGISTERS_DIR}")
endif()
if(TARGET hullform-sim)
  add_dependencies(test_drivers_link hullform-sim)
endif()
# `hullform device` against the simulator.
if(TARGET hullform-sim AND TARGET hullform)
  hf_add_test(NAME drivers_device_cli SRCS device_cli_test.cpp
    DEPS hullform::register_map hullform::io nlohmann_json::nlohmann_json)
  target_compile_definitions(test_drivers_device_cli PRIVATE
    HULLFORM_SIM="$<TARGET_FILE:hullform-sim>"
    HULLFORM_CLI="$<TARGET_FILE:hullform>"
    HULLFORM_REGISTERS_DIR="${HULLFORM_REGISTERS_DIR}"
    HULLFORM_CONFIG_DIR="${CMAKE_SOURCE_DIR}/config")
  add_dependencies(test_drivers_device_cli hullform-sim hullform)
endif()
# Foreign peers: RTU through a socat pty pair, and python3-pymodbus (Debian's /usr/bin/python3).
if(HULLFORM_TEST_SIM)
  hf_add_test(NAME drivers_foreign SRCS foreign_test.cpp
    DEPS hullform::drivers nlohmann_json::nlohmann_json)
  target_compile_definitions(test_drivers_foreign PRIVATE
    HULLFORM_SIM="${HULLFORM_TEST_SIM}"
    HULLFORM_REGISTERS_DIR="${HULLFORM_REGISTERS_DIR}"
    HULLFORM_TEST_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
endif()
if(TARGET hullform-sim)
  add_dependencies(test_drivers_foreign hullform-sim)
endif()
# No peer needed: the scanner's drop folder, value quality, the link's bounded queue.
hf_add_test(NAME drivers_local SRCS drop_folder_test.cpp link_queue_test.cpp
  DEPS hullform::drivers)
# hullformd's PLC server (ModbusServer, laid out by plc.yaml) in process, against libmodbus
# clients, mbpoll and Debian's pymodbus (/usr/bin/python3).
hf_add_test(NAME drivers_modbus_server SRCS modbus_server_test.cpp
  DEPS hullform::modbus_server hullform::process_support nlohmann_json::nlohmann_json)
target_compile_definitions(test_drivers_modbus_server PRIVATE
  HULLFORM_REGISTERS_DIR="${HULLFORM_REGISTERS_DIR}"
  HULLFORM_TEST_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
