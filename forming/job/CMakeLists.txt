# hullform_job: the heating job's plain types (job.hpp), the contract between the planner and
# whatever runs a job (the heating head's driver, the plate plant). A target of its own so that
# the plant can include the job and, by the build, not the planner (docs/architecture.md, "Layout").
add_library(hullform_job INTERFACE)
add_library(hullform::job ALIAS hullform_job)
target_include_directories(hullform_job INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(hullform_job INTERFACE Eigen3::Eigen)
