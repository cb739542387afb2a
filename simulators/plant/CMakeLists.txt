# The plate plant: a discrete elastic shell heated by the plant's own (hidden) process
# constants, scanned like a gantry scanner. It reads the job's plain types from
# forming/include but never links the planner (DESIGN.md §2: the plant does not know the
# controller's model).
hf_add_library(NAME plant
  SRCS
    src/process.cpp
    src/shell.cpp
    src/mesh.cpp
    src/vertical_rays.cpp
    src/plant.cpp
    src/scan.cpp
  PUBLIC_DEPS hullform::geometry hullform::core Eigen3::Eigen)
target_include_directories(hullform_plant PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/forming/include>)
