# The sample plate (949 x 799 x 29 mm), as a Start from the PLC with plate id sample-plate forms it.
design: ../../data/samples/plate.yaml
thickness_mm: 29
