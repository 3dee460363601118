# A small sample of the paper's benchmark: all of `make demo` in a few minutes on 2 cores.
# Loading 2.5x faster than the paper's: top and bottom wall stresses still agree within 5%
# before the peak at this size (docs/accuracy.md).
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
