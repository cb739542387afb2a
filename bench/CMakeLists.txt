# Benchmarks against the peers a user would reach for: SINTEF's SISL (Debian's libsisl-dev,
# static C library), OpenCASCADE, PCL and Open3D. Built when HULLFORM_BENCH=ON; run them with
# scripts/bench. A bench whose peer library is missing is skipped (or runs without that peer),
# with a message saying which package brings it.
set(_hf_benches bench_registration bench_mapping)

# bench/footpoints compares with SISL's closest-point search: built only when SISL is found.
find_library(SISL_LIBRARY NAMES libsisl.a sisl PATHS /usr/lib)
find_path(SISL_INCLUDE_DIR sisl.h)
if(SISL_LIBRARY AND SISL_INCLUDE_DIR)
  find_library(MATH_LIBRARY m)
  add_library(hullform_sisl INTERFACE)
  target_include_directories(hullform_sisl SYSTEM INTERFACE ${SISL_INCLUDE_DIR})
  target_link_libraries(hullform_sisl INTERFACE ${SISL_LIBRARY})
  if(MATH_LIBRARY)
    target_link_libraries(hullform_sisl INTERFACE ${MATH_LIBRARY})
  endif()

  add_executable(bench_footpoints footpoints.cpp)
  set_target_properties(bench_footpoints PROPERTIES OUTPUT_NAME footpoints)
  target_link_libraries(bench_footpoints PRIVATE
    hullform::geometry hullform::io_private hullform_sisl Threads::Threads
    TKernel TKMath TKG3d TKGeomBase TKGeomAlgo TKShHealing)
  target_compile_definitions(bench_footpoints PRIVATE HULLFORM_DATA_DIR="${HULLFORM_DATA_DIR}")
  hf_project_options(bench_footpoints)
  list(APPEND _hf_benches bench_footpoints)
  message(STATUS "bench/footpoints: SISL found (${SISL_LIBRARY})")
else()
  message(STATUS "bench/footpoints: SISL not found, skipped (scripts/setup installs libsisl-dev)")
endif()

# bench/registration's peers. PCL (libpcl-dev, ~500 packages) and Open3D (python3-open3d) are
# not in scripts/setup: scripts/bench installs them. Without PCL the bench still builds and says
# PCL is missing; Open3D is looked for when the bench runs.
find_package(PCL 1.10 QUIET COMPONENTS common kdtree registration)
if(EXISTS /usr/bin/python3)
  set(_hf_peer_python /usr/bin/python3)  # Debian's, where python3-open3d installs
else()
  set(_hf_peer_python python3)
endif()
set(HULLFORM_PEER_PYTHON ${_hf_peer_python} CACHE STRING
    "Python with open3d for bench/registration (HULLFORM_PYTHON overrides it at run time)")

add_executable(bench_registration registration.cpp peers/open3d_icp.cpp)
set_target_properties(bench_registration PROPERTIES OUTPUT_NAME registration)
target_link_libraries(bench_registration PRIVATE hullform::geometry hullform::io
  hullform::scan_support nlohmann_json::nlohmann_json)
target_compile_definitions(bench_registration PRIVATE HULLFORM_DATA_DIR="${HULLFORM_DATA_DIR}"
  HULLFORM_PEERS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/peers"
  HULLFORM_PEER_PYTHON="${HULLFORM_PEER_PYTHON}")
hf_project_options(bench_registration)
if(PCL_FOUND)
  # PCL's headers stay in their own translation unit; its imported targets put them on the
  # include path as SYSTEM, so -Werror does not reach them.
  add_library(bench_peer_pcl STATIC peers/pcl_icp.cpp)
  target_link_libraries(bench_peer_pcl PUBLIC Eigen3::Eigen hullform::geometry
    PRIVATE pcl_registration pcl_search pcl_kdtree pcl_common)
  hf_project_options(bench_peer_pcl)
  # GCC 12 reports Eigen's SSE loads of 3-vectors, inlined into the SVD/Umeyama code the ICP
  # instantiates, as out of bounds (a false positive); it escapes -isystem because the
  # optimiser raises it, so it is turned off here, for this PCL translation unit only.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(bench_peer_pcl PRIVATE -Wno-array-bounds)
  endif()
  target_link_libraries(bench_registration PRIVATE bench_peer_pcl)
  target_compile_definitions(bench_registration PRIVATE HULLFORM_HAVE_PCL)
  message(STATUS "bench/registration: PCL ${PCL_VERSION} found, its ICP joins the bench")
else()
  message(STATUS "bench/registration: PCL not found, the bench runs without it "
                 "(scripts/bench installs libpcl-dev)")
endif()

add_executable(bench_mapping mapping.cpp)
set_target_properties(bench_mapping PROPERTIES OUTPUT_NAME mapping)
target_link_libraries(bench_mapping PRIVATE hullform::geometry hullform::io_private Threads::Threads
  TKernel TKMath TKG3d TKGeomBase TKGeomAlgo)
target_compile_definitions(bench_mapping PRIVATE HULLFORM_DATA_DIR="${HULLFORM_DATA_DIR}")
hf_project_options(bench_mapping)

# bench/pose_search: wrong basins and ambiguous compares over hull strips and sample shapes.
add_executable(bench_pose_search pose_search.cpp)
set_target_properties(bench_pose_search PROPERTIES OUTPUT_NAME pose_search)
target_link_libraries(bench_pose_search PRIVATE hullform::geometry hullform::io
  hullform::scan_support)
target_compile_definitions(bench_pose_search PRIVATE HULLFORM_DATA_DIR="${HULLFORM_DATA_DIR}")
hf_project_options(bench_pose_search)
list(APPEND _hf_benches bench_pose_search)

# bench/sim_cell: one iteration against `hullform-sim serve` over loopback Modbus (scan, plan,
# upload, heat), in wall seconds. It shares hullform-sim's scenario reader and plant setup.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBMODBUS REQUIRED IMPORTED_TARGET libmodbus)
set(_hf_sim_dir ${PROJECT_SOURCE_DIR}/tools/hullform-sim)
add_executable(bench_sim_cell sim_cell.cpp ${_hf_sim_dir}/scenario.cpp ${_hf_sim_dir}/plant_setup.cpp)
set_target_properties(bench_sim_cell PROPERTIES OUTPUT_NAME sim_cell)
target_include_directories(bench_sim_cell PRIVATE ${_hf_sim_dir})
target_link_libraries(bench_sim_cell PRIVATE hullform::cycle hullform::plant hullform::io
  hullform::config hullform::sim_cell hullform::register_map PkgConfig::LIBMODBUS
  nlohmann_json::nlohmann_json)
target_compile_definitions(bench_sim_cell PRIVATE HULLFORM_SIM="$<TARGET_FILE:hullform-sim>"
  HULLFORM_REGISTERS_DIR="${HULLFORM_REGISTERS_DIR}" HULLFORM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(bench_sim_cell hullform-sim)
hf_project_options(bench_sim_cell)
list(APPEND _hf_benches bench_sim_cell)
# bench/links: the drivers' link against a plain libmodbus loop over loopback TCP.
add_executable(bench_links links.cpp)
set_target_properties(bench_links PROPERTIES OUTPUT_NAME links)
target_link_libraries(bench_links PRIVATE hullform::drivers PkgConfig::LIBMODBUS)
hf_project_options(bench_links)
list(APPEND _hf_benches bench_links)
# bench/forming: the offline loop (`hullform-sim form`'s driver, compiled in from tools/) over a
# seeded family of plates. It links what hullform-sim's form path links.
set(_hf_form_loop ${PROJECT_SOURCE_DIR}/tools/hullform-sim)
set(_hf_form_loop_sources ${_hf_form_loop}/form_loop.cpp ${_hf_form_loop}/scenario.cpp
  ${_hf_form_loop}/plant_setup.cpp)
add_executable(bench_forming forming.cpp ${_hf_form_loop_sources})
set_target_properties(bench_forming PROPERTIES OUTPUT_NAME forming)
target_link_libraries(bench_forming PRIVATE hullform::cycle hullform::cycle_report hullform::plant hullform::io
  hullform::config hullform::sim_cell hullform::register_map nlohmann_json::nlohmann_json)
target_compile_definitions(bench_forming PRIVATE HULLFORM_DATA_DIR="${HULLFORM_DATA_DIR}"
  HULLFORM_REGISTERS_DIR="${HULLFORM_REGISTERS_DIR}")
hf_project_options(bench_forming)
list(APPEND _hf_benches bench_forming)

# Every bench program built, for `cmake --build ... --target bench` and scripts/bench.
add_custom_target(bench DEPENDS ${_hf_benches})
# bench/soak: a python driver (it starts processes, reads /proc and the SQLite store and parses
# the simulator's JSON Lines, all with python's standard library), started by a wrapper written
# here so that `build/bench/soak` runs it with this build's hullformd, hullformctl and
# hullform-sim. Its 200 cycles are a bench (scripts/bench); this test runs three, so that the
# bench keeps working (label soak, about a minute).
file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/soak
  CONTENT "#!/bin/sh\n# bench/soak.py with the programs of ${CMAKE_BINARY_DIR}\nHULLFORM_SOAK_COMMAND=\"$0 $*\" exec /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/soak.py --build ${CMAKE_BINARY_DIR} \"$@\"\n"
  FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ
    WORLD_EXECUTE)
add_test(NAME soak_three_cycles COMMAND ${CMAKE_CURRENT_BINARY_DIR}/soak --cycles 3)
set_tests_properties(soak_three_cycles PROPERTIES TIMEOUT 300 LABELS soak
  ENVIRONMENT "TMPDIR=${CMAKE_CURRENT_BINARY_DIR}")
add_dependencies(bench hullformd hullformctl hullform-sim)
