# Benchmarks against the peers a user would reach for: SINTEF's SISL (Debian's libsisl-dev,
# static C library) and OpenCASCADE. Built when HULLFORM_BENCH=ON; run them with scripts/bench.

find_library(SISL_LIBRARY NAMES libsisl.a sisl PATHS /usr/lib REQUIRED)
find_path(SISL_INCLUDE_DIR sisl.h REQUIRED)
find_library(MATH_LIBRARY m)

add_library(hullform_sisl INTERFACE)
target_include_directories(hullform_sisl SYSTEM INTERFACE ${SISL_INCLUDE_DIR})
target_link_libraries(hullform_sisl INTERFACE ${SISL_LIBRARY})
if(MATH_LIBRARY)
  target_link_libraries(hullform_sisl INTERFACE ${MATH_LIBRARY})
endif()

add_executable(bench_footpoints footpoints.cpp)
set_target_properties(bench_footpoints PROPERTIES OUTPUT_NAME footpoints)
target_include_directories(bench_footpoints SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
target_link_libraries(bench_footpoints PRIVATE
  hullform::geometry hullform::io hullform_sisl Threads::Threads
  TKernel TKMath TKG3d TKGeomBase TKGeomAlgo TKShHealing)
target_compile_definitions(bench_footpoints PRIVATE HULLFORM_DATA_DIR="${HULLFORM_DATA_DIR}")
hf_project_options(bench_footpoints)

add_executable(bench_registration registration.cpp)
set_target_properties(bench_registration PROPERTIES OUTPUT_NAME registration)
target_link_libraries(bench_registration PRIVATE hullform::geometry hullform::io)
target_compile_definitions(bench_registration PRIVATE HULLFORM_DATA_DIR="${HULLFORM_DATA_DIR}")
hf_project_options(bench_registration)

add_executable(bench_mapping mapping.cpp)
set_target_properties(bench_mapping PROPERTIES OUTPUT_NAME mapping)
target_include_directories(bench_mapping SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
target_link_libraries(bench_mapping PRIVATE hullform::geometry hullform::io Threads::Threads
  TKernel TKMath TKG3d TKGeomBase TKGeomAlgo)
target_compile_definitions(bench_mapping PRIVATE HULLFORM_DATA_DIR="${HULLFORM_DATA_DIR}")
hf_project_options(bench_mapping)

# Every bench program, for `cmake --build ... --target bench` and scripts/bench.
add_custom_target(bench DEPENDS bench_footpoints bench_registration bench_mapping)
