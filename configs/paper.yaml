# The paper's benchmark (Neveu et al. 2016, §3.1–3.2.1): 5000 polydisperse regular pentagons,
# uniaxial compression of a sample of aspect ratio 1.2 at solid fraction 0.84.
name: paper
seed: 2016
particles:
  n: 5000
  shape: pentagon
  size_ratio: 0.5        # diameters uniform in [0.5, 1.5] d
  orientation: 0.0       # one orientation for all pentagons
box:
  aspect_ratio: 1.2
compaction:
  target_solid_fraction: 0.84
  wall_velocity: 5.0e-3
contact:
  mu_pp: 0.3
  mu_pw: 0.5
cohesion:
  E: 1.0
  nu: 0.25
  sigma_r: 5.0e-3        # sigma_t = sigma_r / (2 (1 + nu)) = 2e-3
  R_over_r: 1.0
  damping_ratio: 1.0
  integration: implicit
loading:
  velocity: 2.0e-5
  stop_drop: 0.5
time:
  dt: 0.1
solver:
  tol: 2.0e-5            # no larger than the loading speed (docs/accuracy.md)
