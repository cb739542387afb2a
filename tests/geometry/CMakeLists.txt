# Geometry kernel tests: known answers on exact NURBS shapes and properties over the corpus in
# shapes.hpp (seeded; every failure prints its seed and inputs).
hf_add_test(NAME geometry_surface   SRCS surface_test.cpp   DEPS hullform::geometry)
hf_add_test(NAME geometry_footpoint SRCS footpoint_test.cpp DEPS hullform::geometry)
hf_add_test(NAME geometry_deviation SRCS deviation_test.cpp DEPS hullform::geometry)
hf_add_test(NAME geometry_sampling  SRCS sampling_test.cpp  DEPS hullform::geometry)
hf_add_test(NAME geometry_registration SRCS registration_test.cpp
  DEPS hullform::geometry hullform::scan_support)
hf_add_test(NAME geometry_registration_reweight SRCS registration_reweight_test.cpp
  DEPS hullform::geometry hullform::scan_support)
hf_add_test(NAME geometry_development SRCS development_test.cpp DEPS hullform::geometry)
hf_add_test(NAME geometry_surface_fit SRCS surface_fit_test.cpp DEPS hullform::geometry)
hf_add_test(NAME geometry_correspondence SRCS correspondence_test.cpp DEPS hullform::geometry)
# The private parallel loops, from geometry/src.
hf_add_test(NAME geometry_parallel SRCS parallel_test.cpp DEPS hullform::geometry)
target_include_directories(test_geometry_parallel PRIVATE ${PROJECT_SOURCE_DIR}/geometry/src)
hf_add_test(NAME geometry_pose_basin SRCS pose_basin_test.cpp
  DEPS hullform::geometry hullform::io hullform::scan_support)
hf_add_test(NAME geometry_fit_exact SRCS fit_exact_test.cpp DEPS hullform::geometry)
