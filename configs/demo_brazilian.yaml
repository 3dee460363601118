# The Brazilian test of the demo's packing: a disc of D = min(W, H) - 1 = 17.3 d (235 pentagons)
# cut from the 400 grains of configs/demo.yaml, split between flat platens. A minute or so on
# one core (it stops at the drop after the split, near 0.4% of D); BTS in report/summary.json.
name: demo_brazilian
seed: 2016
particles:
  n: 400
test:
  kind: brazilian
  diameter: null          # null: min(W, H) - 1 d
loading:
  velocity: 2.0e-5
  record_every: 100
  snapshot_every: 2000
  checkpoint_every: 20000
  max_strain: 0.03
solver:
  tol: 2.0e-5             # no larger than the loading speed (docs/accuracy.md)
