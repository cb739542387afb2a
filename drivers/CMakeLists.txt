# drivers/: the device side of hullformd. hullform_register_map is the register-map codec
# alone (load, validate, encode/decode, block splitting, CRC-32), without libmodbus, so the
# simulators link it without the link layer.
hf_add_library(NAME register_map
  SRCS src/register_map.cpp src/register_codec.cpp
  PUBLIC_DEPS hullform::core
  PRIVATE_DEPS hullform::config)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBMODBUS REQUIRED IMPORTED_TARGET libmodbus)
find_package(Threads REQUIRED)
# hullform_modbus_server: the server side (register banks laid out by a map, answered by
# libmodbus; Modbus TCP connections on a thread of their own), shared by hullformd's PLC server
# and the simulated cell's devices, without the link layer. Its headers name libmodbus types.
hf_add_library(NAME modbus_server
  SRCS src/register_bank.cpp src/modbus_server.cpp
  PUBLIC_DEPS hullform::register_map PkgConfig::LIBMODBUS Threads::Threads)
# hullform_drivers: the link layer (one libmodbus context per link, on its own thread, results
# posted to the caller's Boost.Asio io_context) and the devices over it.
find_package(Boost 1.74 REQUIRED)
hf_add_library(NAME drivers
  SRCS src/link.cpp src/device.cpp src/drop_folder.cpp src/head_job.cpp
  PUBLIC_DEPS hullform::register_map hullform::modbus_server hullform::config hullform::job
    Boost::headers
    Threads::Threads
  PRIVATE_DEPS PkgConfig::LIBMODBUS)
