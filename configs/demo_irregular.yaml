# The demo sample (configs/demo.yaml) with irregular grains: random convex polygons of 5 to 8
# vertices inscribed in the deposited discs, elongations 1 to 1.5, angularity 0.5
# (docs/model.md, "Grain shapes"). Pack -> report in a few minutes on 2 cores.
name: demo_irregular
seed: 2016
particles:
  n: 400
  shape: irregular
  orientation: random
  n_vertices_min: 5
  n_vertices_max: 8
  elongation_min: 1.0
  elongation_max: 1.5
  angularity: 0.5
loading:
  velocity: 2.0e-5
  record_every: 100
  snapshot_every: 5000
  checkpoint_every: 20000
  max_strain: 0.03
solver:
  tol: 2.0e-5             # no larger than the loading speed (docs/accuracy.md)
