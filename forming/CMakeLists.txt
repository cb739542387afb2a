# hullform_forming: strain analysis on the mapping grid, the process model (heat input ->
# angle and shrinkage), the heating-line planner and its calibration. Depends on geometry only.
# The job it emits is its own target (job/), which the plant links instead of the planner.
add_subdirectory(job)
hf_add_library(NAME forming
  SRCS
    src/calibration.cpp
    src/candidates.cpp
    src/planner.cpp
    src/process_model.cpp
    src/response.cpp
    src/strain.cpp
    src/streamlines.cpp
  PUBLIC_DEPS hullform::core hullform::geometry hullform::job)
