# The overnight cycle of `scripts/demo`: the sample plate (949 x 799 x 29 mm, bowl to saddle) on
# the simulated cell, its PLC resetting hullformd and starting the cycle by plate id (hullformd
# reads designs/sample-plate.yaml for it), its crane turning the plate when asked.
# The plant answers 20 % more angle and 15 % less shrinkage than the planner's nominal model,
# scattered 7 % per pass; the scanner has the paper's 0.5 mm noise.
name: overnight
design: ../data/samples/plate.yaml
thickness_mm: 29
plant:
  angle_gain: 1.2
  shrink_gain: 0.85
  scatter: 0.07
scanner:
  noise_mm: 0.5
  spacing_mm: 10
placement:
  x_mm: 800
  y_mm: -300
  yaw_deg: 25
max_iterations: 5
tolerance:
  max_mm: 10
  rms_mm: 3
seed: 1
plc:
  # Simulated seconds from the cell's start: at the demo's time scale, a few wall seconds, by
  # which hullformd is up and sees the devices.
  script:
    - {at_s: 600, command: reset}
    - {at_s: 1000, command: start, plate: sample-plate}
crane:
  turn_over_s: 300
