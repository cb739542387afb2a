# drivers/: the device side of hullformd. hullform_register_map is the register-map codec
# alone (load, validate, encode/decode, block splitting, CRC-32), without libmodbus, so the
# simulators link it without the link layer.
hf_add_library(NAME register_map
  SRCS src/register_map.cpp src/register_codec.cpp
  PUBLIC_DEPS hullform::core
  PRIVATE_DEPS hullform::config)
# hullform_drivers: the link layer (one libmodbus context per link, on its own thread, results
# posted to the caller's Boost.Asio io_context) and the devices over it.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBMODBUS REQUIRED IMPORTED_TARGET libmodbus)
find_package(Boost 1.74 REQUIRED)
hf_add_library(NAME drivers
  SRCS src/link.cpp src/device.cpp src/drop_folder.cpp
  PUBLIC_DEPS hullform::register_map hullform::config Boost::headers Threads::Threads
  PRIVATE_DEPS PkgConfig::LIBMODBUS)
