# A stern shell plate of the full-scale Series 60 hull (data/samples/series60-stern.yaml),
# 20 mm thick, formed from its developed plate. Plant 25 % more angle, 15 % less shrinkage,
# scattered 6 % per pass.
name: series60-stern
design: ../data/samples/series60-stern.yaml
thickness_mm: 20
plant:
  angle_gain: 1.25
  shrink_gain: 0.85
  scatter: 0.06
  mesh_edge_mm: 25
scanner:
  noise_mm: 0.5
  spacing_mm: 12
placement:
  x_mm: 1500
  y_mm: 0
  yaw_deg: 80
max_iterations: 5
seed: 3
