# yaml-language-server: $schema=../docs/user-guide/scene.schema.json
# Beyond the paper (its conclusion's next steps): many toner of mixed size and Q/M, with
# Stokes air drag, over a wider periodic region.
#
# 1000 toner (scale with --set particles.0.count=10000 and a wider domain) with log-normal
# radii (median 3.2 um, sigma 0.15, clipped to [2, 5] um) and normally distributed Q/M
# (20 +- 4 uC/g), in rows resting on the roll, over 8 field periods (x in [-1.6, 1.6] mm;
# the image pattern of Eqs. 32-33 repeats every 2 L = 400 um, so there are 8 image areas).
# Air drag F = -6 pi mu_air r v. Everything else as configs/toner.yaml. SI units.
name: toner_many
simulation:
  dt: 1.0e-8
  precision: float64
  seed: 11
materials:
  toner: {youngs_modulus: 4.9e+6, poisson_ratio: 0.23, density: 1100.0}
  surface: {youngs_modulus: 3.9e+7, poisson_ratio: 0.25, density: 1100.0}
friction:
  toner/toner: 2.5e-3
  toner/surface: 1.7e-3
walls:
  - {name: opc, kind: halfplane, point: [0.0, 0.0], normal: [0.0, 1.0], material: surface}
  - {name: roll, kind: halfplane, point: [0.0, 200.0e-6], normal: [0.0, -1.0], material: surface}
domain: {xmin: -1.6e-3, xmax: 1.6e-3, ymin: 0.0, ymax: 200.0e-6, periodic_x: true}
contact:
  normal: hertz
  damping: critical
  max_overlap_ratio: 0.35
forces:
  electrostatic:
    half_period: 200.0e-6
    image_half_width: 30.0e-6
    gap: 200.0e-6
    v_charge: 500.0
    n_terms: 50
    periods: 1
  drag:
    air_viscosity: 1.81e-5    # Pa s
particles:
  - kind: layer
    count: 1000
    radius_distribution: {distribution: lognormal, median: 3.2e-6, sigma: 0.15, min: 2.0e-6, max: 5.0e-6}
    material: toner
    surface_y: 200.0e-6
    side: below
    x_range: [-1.6e-3, 1.6e-3]
    charge_to_mass_distribution: {distribution: normal, mean: 0.02, std: 0.004, min: 0.004}
output:
  frames: 100
  image_width: 1200
  fps: 20
