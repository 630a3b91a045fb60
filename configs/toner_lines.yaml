# yaml-language-server: $schema=../docs/user-guide/scene.schema.json
# Lines against a solid area (beyond the paper; issue 27, docs/physics/development.md).
#
# One OPC period of 4 mm (periodic) carries lines of 1, 2, 4 and 8 pixels at 600 dpi (42, 85,
# 169 and 339 um) and a 400 um solid area, each centred in its own 800 um fifth of the
# period, 0 V on the 500 V charged OPC; the paper's gap (200 um) and roll voltage (+1200 V
# for 0.3 of each 500 us period, then -300 V) for one period (0.5 ms, 50,000 steps). The OPC
# is a 20 um dielectric layer (relative permittivity 3) over a grounded substrate; the latent
# image is its surface potential with the roll grounded, its field exact (the closed form of
# the profile's edges). 1200 toner (log-normal radii, median 3.2 um; Q/M 20 +- 4 uC/g) rest
# on the roll in about 2 rows; the supply stands for 0.5 mg/cm^2 (each disc a row of point
# charges along z, the spacing set from it: about 10 um), with space charge (every toner's
# field on every other, with the images in the roll and in the layered OPC), DMT adhesion
# (w = 1e-4 J/m^2) and Stokes drag.
#
# Results: development_areas.csv and development_areas.png (developed mass per area of each
# line and the solid against the width, and what limits each), development.csv/png against
# time, fates.csv. SI units.
name: toner_lines
simulation:
  dt: 1.0e-8
  precision: float64
  seed: 27
materials:
  toner: {youngs_modulus: 4.9e+6, poisson_ratio: 0.23, density: 1100.0}
  surface: {youngs_modulus: 3.9e+7, poisson_ratio: 0.25, density: 1100.0}
friction:
  toner/toner: 2.5e-3
  toner/surface: 1.7e-3
walls:
  - {name: opc, kind: halfplane, point: [0.0, 0.0], normal: [0.0, 1.0], material: surface}
  - {name: roll, kind: halfplane, point: [0.0, 200.0e-6], normal: [0.0, -1.0], material: surface}
domain: {xmin: -2.0e-3, xmax: 2.0e-3, ymin: 0.0, ymax: 200.0e-6, periodic_x: true}
contact:
  normal: hertz
  damping: critical
  max_overlap_ratio: 0.35
  adhesion: {model: dmt, work_of_adhesion: 1.0e-4}   # J/m^2
forces:
  electrostatic:
    half_period: 2.0e-3      # m: one OPC period of 4 mm holds the five image areas
    gap: 200.0e-6
    v_charge: 500.0
    method: closed_form
    latent_image: {kind: lines, lines_px: [1, 2, 4, 8], dpi: 600.0, solid_width: 4.0e-4}
    photoconductor: {thickness: 20.0e-6, relative_permittivity: 3.0}
    v_high: 1200.0
    v_low: -300.0
    frequency: 2000.0
    duty: 0.3
    high_first: true
    periods: 1
  space_charge:
    supply_mass_per_area: 5.0e-3   # kg/m^2 (0.5 mg/cm^2): sets the row spacing along z
    refresh_every: 4
  drag:
    air_viscosity: 1.81e-5
particles:
  - kind: layer
    count: 1200
    radius_distribution: {distribution: lognormal, median: 3.2e-6, sigma: 0.15, min: 2.0e-6, max: 5.0e-6}
    material: toner
    surface_y: 200.0e-6
    side: below
    x_range: [-2.0e-3, 2.0e-3]
    charge_to_mass_distribution: {distribution: normal, mean: 0.02, std: 0.004, min: 0.004}
output:
  frames: 50
  image_width: 1600
  fps: 25
