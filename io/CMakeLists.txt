# hullform_io: surface files (native YAML, IGES/STEP through OpenCASCADE), point files
# (XYZ/CSV text, PLY), the compare report (SVG, CSV, JSON, HTML), heating jobs (JSON) and
# process-model constants (YAML).
hf_add_library(NAME io
  SRCS
    src/child_process.cpp
    src/compare_report.cpp
    src/compare_report_svg.cpp
    src/file_util.cpp
    src/job_file.cpp
    src/mapping_file.cpp
    src/occt_surface.cpp
    src/point_file.cpp
    src/point_ply.cpp
    src/point_text.cpp
    src/process_model_file.cpp
    src/surface_cad.cpp
    src/surface_file.cpp
    src/surface_yaml.cpp
  PUBLIC_DEPS hullform::core hullform::geometry hullform::forming nlohmann_json::nlohmann_json TKernel TKMath TKG3d
  PRIVATE_DEPS hullform::config yaml-cpp TKXSBase TKIGES TKSTEP TKSTEPBase TKGeomBase TKBRep)
# occt_surface.hpp includes OpenCASCADE headers, so users need them too (as system headers:
# OpenCASCADE's own code does not pass our warning flags).
target_include_directories(hullform_io SYSTEM PUBLIC ${OpenCASCADE_INCLUDE_DIR})
