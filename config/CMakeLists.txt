# hullform_config: typed YAML reading with FILE:LINE:COL errors, shared by every YAML reader
# (surfaces, process models, scenarios, register maps, cell configurations). The register maps
# themselves are data in registers/.
hf_add_library(NAME config
  SRCS
    src/text.cpp
    src/yaml.cpp
  PUBLIC_DEPS hullform::core yaml-cpp)

# Where tests and tools find the shipped register maps.
set(HULLFORM_REGISTERS_DIR ${CMAKE_CURRENT_SOURCE_DIR}/registers CACHE INTERNAL "")
