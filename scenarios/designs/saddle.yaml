# The saddle plate of scenarios/saddle.yaml, for a Start from the PLC with plate id saddle.
design: ../../data/samples/saddle.yaml
thickness_mm: 25
