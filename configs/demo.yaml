# A small sample of the paper's benchmark: all of `make demo` in a few minutes on 2 cores.
# Loading 2.5x faster than the paper's (the stiffness and peak stress do not change with the
# speed at this size once solver.tol <= loading.velocity: docs/accuracy.md).
name: demo
seed: 2016
particles:
  n: 400
loading:
  velocity: 5.0e-5
  record_every: 40
  snapshot_every: 2000
  checkpoint_every: 10000
  max_strain: 0.03
solver:
  tol: 5.0e-5             # no larger than the loading speed (docs/accuracy.md)
