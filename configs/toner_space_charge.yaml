# yaml-language-server: $schema=../docs/user-guide/scene.schema.json
# Space-charge-limited development (beyond the paper; issue 10, docs/physics/space_charge.md).
#
# The paper's gap, image pattern and roll voltage (configs/toner.yaml: h = 200 um, 2 L =
# 400 um, b = 30 um, V_ch = 500 V, +1200 V for 0.3 of each 500 us period, then -300 V) over
# 8 image periods (x in [-1.6, 1.6) mm, periodic) and 3 field periods (1.5 ms, 150,000
# steps). Supply: 2400 toner resting on the roll in about 5 rows, log-normal radii (median
# 3.2 um, sigma 0.15, 2-5 um), Q/M normal 20 +- 4 uC/g (q = (Q/M) m, the paper's scaling).
#
# Beyond the paper:
# - space charge: every toner's field on every other one with the images in the grounded OPC
#   and roll, and each toner's own image force (2D: each disc is a row of toner along z,
#   6.4 um apart, the mean diameter: a line charge q / D);
# - adhesion (DMT, F = 2 pi w R* in contact) with w = 1e-4 J/m^2: 2.5 nN for a 4 um toner on
#   a wall, about 1/100 of the 250 nN measured for 7 um toner (DeJesus et al. 2008; at that
#   value no field of this gap detaches any toner, see docs/physics/space_charge.md);
# - Stokes air drag.
# The developed mass per area on the image areas and the fog against time, with the space-
# charge limit of a uniform layer, are in development.csv and development.png; the fate of
# every toner in fates.csv. SI units.
name: toner_space_charge
simulation:
  dt: 1.0e-8
  precision: float64
  seed: 10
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
  adhesion: {model: dmt, work_of_adhesion: 1.0e-4}   # J/m^2
forces:
  electrostatic:
    half_period: 200.0e-6
    image_half_width: 30.0e-6
    gap: 200.0e-6
    v_charge: 500.0
    n_terms: 50
    v_high: 1200.0
    v_low: -300.0
    frequency: 2000.0
    duty: 0.3
    high_first: true
    periods: 3
  space_charge:
    depth: 6.4e-6          # m: one disc per mean toner diameter along z
    refresh_every: 2       # steps: the field evaluated every 2nd step and kept in between
    # (1.5x faster; this scene with 1, 2, 4: 1.558, 1.562, 1.583 mg/cm^2 developed, against
    # 1.564 with every step at tolerance 1e-6: the spread of the run's own sensitivity)
    # defaults: cutoff 20 um, tolerance 1e-4 per far source (37 modes), image_force: true;
    # enabled: false keeps depth for the masses per area and turns the force off (with
    # refresh_every: null, which belongs to the force)
  drag:
    air_viscosity: 1.81e-5 # Pa s
particles:
  - kind: layer
    count: 2400
    radius_distribution: {distribution: lognormal, median: 3.2e-6, sigma: 0.15, min: 2.0e-6, max: 5.0e-6}
    material: toner
    surface_y: 200.0e-6
    side: below
    x_range: [-1.6e-3, 1.6e-3]
    charge_to_mass_distribution: {distribution: normal, mean: 0.02, std: 0.004, min: 0.004}
output:
  frames: 150
  image_width: 1600
  fps: 25
