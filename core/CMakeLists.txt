# Header-only vocabulary shared by every library: Result<T>, Error, HF_EXPECTS, angle units,
# HTML escaping.
add_library(hullform_core INTERFACE)
add_library(hullform::core ALIAS hullform_core)
target_include_directories(hullform_core INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
