# libFuzzer targets, one per parser (built only with -DHULLFORM_FUZZ=ON and clang; see
# scripts/fuzz-short). The libraries they call are instrumented too, so the fuzzer sees
# coverage inside them and ASan/UBSan catch errors there.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "HULLFORM_FUZZ=ON needs clang (-DCMAKE_CXX_COMPILER=clang++)")
endif()

set(HF_FUZZ_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=undefined
                       -fno-omit-frame-pointer)
foreach(lib hullform_io hullform_geometry hullform_config hullform_register_map)
  target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link ${HF_FUZZ_SANITIZERS})
endforeach()

function(hf_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS" ${ARGN})
  add_executable(${name} ${name}.cpp ${ARG_SRCS})
  if(ARG_DEPS)
    target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  else()
    target_link_libraries(${name} PRIVATE hullform::io)
  endif()
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer ${HF_FUZZ_SANITIZERS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer ${HF_FUZZ_SANITIZERS})
endfunction()

hf_add_fuzzer(fuzz_surface_yaml)
hf_add_fuzzer(fuzz_points_text)
hf_add_fuzzer(fuzz_ply)
hf_add_fuzzer(fuzz_register_map DEPS hullform::register_map)
# The cell file (and --set options after a NUL byte); relative maps resolve in config/examples.
hf_add_fuzzer(fuzz_cell_config DEPS hullform::config)
target_compile_definitions(fuzz_cell_config PRIVATE HULLFORM_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
# The scenario reader lives in hullform-sim; its source is compiled in (instrumented).
hf_add_fuzzer(fuzz_scenario SRCS ${PROJECT_SOURCE_DIR}/tools/hullform-sim/scenario.cpp
  DEPS hullform::config)
target_include_directories(fuzz_scenario PRIVATE ${PROJECT_SOURCE_DIR}/tools/hullform-sim)
# The scenario's default register maps, as hullform-sim has them.
target_compile_definitions(fuzz_scenario PRIVATE HULLFORM_REGISTERS_DIR="${HULLFORM_REGISTERS_DIR}")
# The fault-script reader of the simulated cell; its source is compiled in (instrumented),
# without the cell's servers.
hf_add_fuzzer(fuzz_fault_script SRCS ${PROJECT_SOURCE_DIR}/simulators/cell/src/faults.cpp
  DEPS hullform::config nlohmann_json::nlohmann_json)
target_include_directories(fuzz_fault_script PRIVATE ${PROJECT_SOURCE_DIR}/simulators/cell/include)
