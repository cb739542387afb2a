design: plate.yaml
name: [a]
plant: {angle_gian: 1}
nodes: [16, 16]
---
seed: 1
