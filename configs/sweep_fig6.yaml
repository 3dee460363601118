# The paper's Fig. 6: stress-strain curves for mean bond coordinations z = 6, 5, 4, 3,
# at the solid fraction 0.84.
# granfrac sweep configs/sweep_fig6.yaml --workers 4
name: fig6_coordination
base: demo.yaml
set:
  compaction.target_solid_fraction: 0.84
vary:
  cohesion.z_target: [6, 5, 4, 3]
repeats: 2
