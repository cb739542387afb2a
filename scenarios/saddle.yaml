# The saddle plate, formed from its developed plate; plant 10-30 % off the planner's model and
# scattered per pass, scanner noise 0.5 mm.
name: saddle
design: ../data/samples/saddle.yaml
thickness_mm: 25
plant:
  angle_gain: 0.8
  shrink_gain: 1.2
  scatter: 0.08
scanner:
  noise_mm: 0.5
  spacing_mm: 10
placement:
  x_mm: 1500
  y_mm: 400
  yaw_deg: -40
max_iterations: 5
seed: 2
