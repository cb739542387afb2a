# The simulated cell: the scanner gantry and the heating head as Modbus servers over the
# plate plant, laid out by the register maps through the drivers' codec (not the link layer).
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBMODBUS REQUIRED IMPORTED_TARGET libmodbus)
find_package(Threads REQUIRED)
hf_add_library(NAME sim_cell
  SRCS
    src/events.cpp
    src/device.cpp
    src/gantry.cpp
    src/head.cpp
    src/faults.cpp
    src/pass_buffer.cpp
    src/plant_state.cpp
    src/cell.cpp
  PUBLIC_DEPS hullform::plant hullform::register_map hullform::modbus_server
    nlohmann_json::nlohmann_json
  PRIVATE_DEPS hullform::config PkgConfig::LIBMODBUS Threads::Threads)
