# A small sample of the paper's benchmark: all of `make demo` in a few minutes on 2 cores.
# 400 pentagons, the paper's parameters and loading speed (at 400 grains a test at 2.5x the
# speed kept its walls within 5% of each other up to the first bursts of breakage only:
# docs/fidelity.md).
name: demo
seed: 2016
particles:
  n: 400
loading:
  velocity: 2.0e-5
  record_every: 100
  snapshot_every: 5000
  checkpoint_every: 20000
  max_strain: 0.03
solver:
  tol: 2.0e-5             # no larger than the loading speed (docs/accuracy.md)
