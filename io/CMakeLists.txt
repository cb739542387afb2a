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
    src/occt_session.cpp
    src/occt_surface.cpp
    src/point_file.cpp
    src/point_ply.cpp
    src/point_text.cpp
    src/process_model_file.cpp
    src/surface_cad.cpp
    src/surface_file.cpp
    src/surface_iges.cpp
    src/surface_step.cpp
    src/surface_wire.cpp
    src/surface_yaml.cpp
  PUBLIC_DEPS hullform::core hullform::geometry hullform::forming nlohmann_json::nlohmann_json
  PRIVATE_DEPS hullform::config yaml-cpp TKernel TKMath TKG3d TKXSBase TKIGES TKSTEP TKSTEPBase TKGeomBase TKBRep)
# OpenCASCADE stays behind the library: no public header includes it. Its headers are system
# headers here (its own code does not pass our warning flags).
target_include_directories(hullform_io SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})

# For the white-box tests and the bench programs that compare with OpenCASCADE: the private
# headers (occt_surface.hpp, child_process.hpp) and OpenCASCADE's own.
add_library(hullform_io_private INTERFACE)
add_library(hullform::io_private ALIAS hullform_io_private)
target_include_directories(hullform_io_private INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(hullform_io_private SYSTEM INTERFACE ${OpenCASCADE_INCLUDE_DIR})
target_link_libraries(hullform_io_private INTERFACE hullform::io TKernel TKMath TKG3d)

# What one iteration of the cycle leaves behind (iteration row, table, artifacts): above io
# and cycle both (io/cycle_report/CMakeLists.txt).
add_subdirectory(cycle_report)
