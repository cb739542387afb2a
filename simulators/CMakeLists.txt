# Simulators of the cell. plant/ is the physical plate model the closed loop is tested
# against; the Modbus device simulators join here later.
add_subdirectory(plant)
