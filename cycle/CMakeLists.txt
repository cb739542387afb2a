# hullform_cycle: one iteration of the forming loop, whoever scans and heats — the prepared
# plate (development, node pairs, mid-surface) and the step scan -> compare -> acceptance ->
# fit -> dual alignment -> correspondences -> calibrate -> plan. No plant, no devices, no
# files: `hullform-sim form` drives it with the plate plant, hullformd with the cell's devices.
hf_add_library(NAME cycle
  SRCS
    src/acceptance.cpp
    src/plate.cpp
    src/step.cpp
    src/stop_rules.cpp
  PUBLIC_DEPS hullform::core hullform::geometry hullform::forming)
