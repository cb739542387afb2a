# hullform_config: typed YAML reading with FILE:LINE:COL errors, shared by every YAML reader
# (surfaces, process models, scenarios, register maps, cell configurations). The register maps
# themselves are data in registers/.
hf_add_library(NAME config
  SRCS
    src/text.cpp
    src/yaml.cpp
    src/cell.cpp
  PUBLIC_DEPS hullform::core yaml-cpp)
