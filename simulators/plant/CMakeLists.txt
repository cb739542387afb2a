# The plate plant: a discrete elastic shell heated by the plant's own (hidden) process
# constants, scanned like a gantry scanner. It links the job's plain types (hullform::job) and
# not the planner, so a planner header does not even resolve here (docs/architecture.md, "Layout": the plant
# does not know the controller's model).
hf_add_library(NAME plant
  SRCS
    src/process.cpp
    src/shell.cpp
    src/mesh.cpp
    src/vertical_rays.cpp
    src/plant.cpp
    src/scan.cpp
  PUBLIC_DEPS hullform::geometry hullform::core hullform::job Eigen3::Eigen)
