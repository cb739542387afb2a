# Scans for registration tests and benches (header only): plates placed anywhere on the bed,
# sampled with noise and gross outliers, strips cut from hull surfaces, corner errors.
if(TARGET hullform::geometry)
  add_library(hullform_scan_support INTERFACE)
  add_library(hullform::scan_support ALIAS hullform_scan_support)
  target_include_directories(hullform_scan_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(hullform_scan_support INTERFACE hullform::geometry)
endif()

# Running programs from tests (a folder of the test's own, a command with its output captured).
add_library(hullform_process_support INTERFACE)
add_library(hullform::process_support ALIAS hullform_process_support)
target_include_directories(hullform_process_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(hullform_process_support INTERFACE GTest::gtest)
