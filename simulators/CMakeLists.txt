# Simulators of the cell. plant/ is the physical plate model the closed loop is tested
# against.
add_subdirectory(plant)
