# A packing from a file (packing.source: file): 240 convex grains of a 30 mm x 36 mm slice in
# WKT (configs/data/slice_mm.wkt, its box on its "# bbox:" line), rescaled to unit mean
# diameter, smoothed at the top and bottom walls, then bonded and loaded like the demo
# (docs/config.md, "Packings from a file"). Pack -> report in a few minutes on 2 cores.
name: demo_file
seed: 2016
packing:
  source: file
  file: data/slice_mm.wkt   # found beside this config
  length_unit: mm
loading:
  velocity: 2.0e-5
  record_every: 100
  snapshot_every: 5000
  checkpoint_every: 20000
  max_strain: 0.03
solver:
  tol: 2.0e-5             # no larger than the loading speed (docs/accuracy.md)
