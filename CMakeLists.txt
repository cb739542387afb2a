cmake_minimum_required(VERSION 3.25)
project(hullform VERSION 0.1.0 LANGUAGES C CXX)

# Release unless told otherwise: the geometry kernel is the hot path of every tool.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(HULLFORM_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(HULLFORM_TSAN "Build with ThreadSanitizer (scripts/test runs the drivers' tests so)" OFF)
option(HULLFORM_DRIVERS_ONLY
  "Configure only core, config, drivers and their tests (the small ThreadSanitizer build)" OFF)
set(HULLFORM_SIM_BINARY "" CACHE FILEPATH
  "hullform-sim for the drivers' tests when this build does not make it (HULLFORM_DRIVERS_ONLY)")
option(HULLFORM_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(HULLFORM_BENCH "Build bench/ programs (one whose peer library is missing is skipped)" ON)
option(HULLFORM_WERROR "Treat warnings on project code as errors" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(HullformHelpers)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(OpenCASCADE REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(GTest REQUIRED)

enable_testing()

# Where tests and the demo find shipped data.
set(HULLFORM_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data)
# Public hull IGES files (copies of ../shared/data, with their sources and licences in
# data/hulls/README.md): in the repository so that a clone on its own tests them.
set(HULLFORM_HULL_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data/hulls)
# The register maps the simulators serve and the drivers and tests read by default.
set(HULLFORM_REGISTERS_DIR ${CMAKE_CURRENT_SOURCE_DIR}/config/registers)

add_subdirectory(core)
# config/ (typed YAML reading, register maps) and drivers/ (the register-map codec) come
# before io/ and tools/, which read YAML and maps through them.
add_subdirectory(config)
if(HULLFORM_DRIVERS_ONLY)
  # The heating job's plain types, which the head's driver uploads (forming/ adds it otherwise).
  add_subdirectory(forming/job)
endif()
add_subdirectory(drivers)
if(NOT HULLFORM_DRIVERS_ONLY)
  add_subdirectory(geometry)
  add_subdirectory(forming)
  add_subdirectory(io)
  # cycle/: one iteration of the loop (above geometry and forming, below tools and the daemon).
  add_subdirectory(cycle)
  add_subdirectory(simulators)
  # daemon/: hullformd's state machine, store and control socket (above cycle and the drivers).
  add_subdirectory(daemon)
  add_subdirectory(tools)
endif()
add_subdirectory(tests)
if(HULLFORM_BENCH AND NOT HULLFORM_DRIVERS_ONLY)
  add_subdirectory(bench)
endif()
if(HULLFORM_FUZZ)
  add_subdirectory(fuzz)
endif()
