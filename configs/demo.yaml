# A small sample of the paper's benchmark: all of `make demo` in a few minutes on 2 cores.
# Loading 5x faster than the paper's (still quasi-static at this size: see docs/accuracy.md).
name: demo
seed: 2016
particles:
  n: 400
loading:
  velocity: 1.0e-4
  record_every: 20
  snapshot_every: 1000
  checkpoint_every: 5000
  max_strain: 0.03
