# hullform_cycle_report: what one iteration of the cycle leaves for people and for the store,
# shared by `hullform-sim form` and hullformd — the iteration row (the paper's Table 1), its
# table line and JSON, the iteration's folder of artifacts, and the cycle's page over them. It
# sits above both io (the file formats) and cycle (the step), so that cycle itself stays free of
# files.
hf_add_library(NAME cycle_report
  SRCS
    src/iteration_row.cpp
    src/iteration_artifacts.cpp
    src/cycle_page.cpp
  PUBLIC_DEPS hullform::core hullform::cycle hullform::io nlohmann_json::nlohmann_json)
