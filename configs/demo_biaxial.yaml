# A biaxial test of the demo's packing: the 400 pentagons of configs/demo.yaml between
# lateral walls that hold σ3 = 1.4e-3 E (0.2 of the demo's UCS, 7.1e-3 E) while the top wall
# compresses; a few minutes on one core. σ1, σ3 and the volumetric strain are in load.h5.
name: demo_biaxial
seed: 2016
particles:
  n: 400
test:
  kind: biaxial
  confining_stress: 1.4e-3
loading:
  velocity: 2.0e-5
  record_every: 100
  snapshot_every: 5000
  checkpoint_every: 20000
  max_strain: 0.016       # 3 x the uniaxial peak strain: the deviator need not halve
solver:
  tol: 2.0e-5             # no larger than the loading speed (docs/accuracy.md)
