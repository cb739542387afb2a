# Simulators of the cell. plant/ is the physical plate model the closed loop is tested
# against; cell/ serves the gantry and the heating head over Modbus on top of it.
add_subdirectory(plant)
add_subdirectory(cell)
