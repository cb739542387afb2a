# One helper per kind of target, so every library gets the same warnings and
# sanitizer flags without touching global CMAKE_CXX_FLAGS.

function(hf_project_options target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
                                           -Wold-style-cast -Wcast-align)
  # GCC 12 reports std::string copies at -O3 as overlapping memcpy (GCC bug 105329).
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${target} PRIVATE -Wno-restrict)
  endif()
  if(HULLFORM_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  hf_sanitize(${target})
endfunction()

function(hf_sanitize target)
  if(HULLFORM_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
                                             -fno-sanitize-recover=undefined)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
  if(HULLFORM_TSAN)
    # GCC warns that TSan does not model std::atomic_thread_fence (Boost.Asio's handler
    # recycling uses one); the fence pairs with atomics TSan does see.
    target_compile_options(${target} PRIVATE -fsanitize=thread -fno-omit-frame-pointer -Wno-tsan)
    target_link_options(${target} PRIVATE -fsanitize=thread)
  endif()
endfunction()

# hf_add_library(NAME geometry SRCS ... PUBLIC_DEPS ... PRIVATE_DEPS ...)
# makes hullform_<NAME> with alias hullform::<NAME>; headers in <folder>/include.
function(hf_add_library)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  set(target hullform_${ARG_NAME})
  add_library(${target} STATIC ${ARG_SRCS})
  add_library(hullform::${ARG_NAME} ALIAS ${target})
  target_include_directories(${target} PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                        PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(${target} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  hf_project_options(${target})
endfunction()

# hf_add_test(NAME geometry_surface SRCS ... DEPS ...)
function(hf_add_test)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;DEPS" ${ARGN})
  set(target test_${ARG_NAME})
  add_executable(${target} ${ARG_SRCS})
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE
    HULLFORM_DATA_DIR="${HULLFORM_DATA_DIR}"
    HULLFORM_HULL_DATA_DIR="${HULLFORM_HULL_DATA_DIR}"
    HULLFORM_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/tests/data")
  hf_project_options(${target})
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()
