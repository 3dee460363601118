# The paper's Fig. 5: macroscopic Young's modulus E_M against the solid fraction.
# granfrac sweep configs/sweep_fig5.yaml --workers 4
name: fig5_solid_fraction
base: demo.yaml
vary:
  compaction.target_solid_fraction: [0.60, 0.66, 0.72, 0.78, 0.84]
repeats: 2
