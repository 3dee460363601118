# The demo sample (configs/demo.yaml) with Voronoi grains: the cells of a seeded tessellation
# of the box (2 Lloyd steps), offset inwards by the gap that gives φ = 0.84; no deposit and no
# compaction (docs/model.md, "Grain shapes"). Pack -> report in a few minutes on 2 cores.
name: demo_voronoi
seed: 2016
particles:
  n: 400
  shape: voronoi
  voronoi_lloyd: 2
compaction:
  target_solid_fraction: 0.84
loading:
  velocity: 2.0e-5
  record_every: 100
  snapshot_every: 5000
  checkpoint_every: 20000
  max_strain: 0.03
solver:
  tol: 2.0e-5             # no larger than the loading speed (docs/accuracy.md)
