add_subdirectory(hullform)
