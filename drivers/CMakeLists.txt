# drivers/: the device side of hullformd. hullform_register_map is the register-map codec
# alone (load, validate, encode/decode, block splitting, CRC-32), without libmodbus, so the
# simulators link it without the link layer.
hf_add_library(NAME register_map
  SRCS src/register_map.cpp src/register_codec.cpp
  PUBLIC_DEPS hullform::core
  PRIVATE_DEPS hullform::config)
