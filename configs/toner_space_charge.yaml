# yaml-language-server: $schema=../docs/user-guide/scene.schema.json
# Space-charge-limited development (beyond the paper; issues 10 and 27,
# docs/physics/space_charge.md).
#
# The paper's gap (h = 200 um) and image period (2 L = 400 um) over 2 periods (x in
# [-0.4, 0.4) mm, periodic), each with a 200 um solid image area at 0 V on the OPC charged to
# 700 V. The OPC is a 20 um dielectric layer (relative permittivity 3) over a grounded
# substrate. The roll is held at a DC bias of 600 V (v_high = v_low) for 0.5 ms (50,000
# steps): 600 V of drive over the image areas, 100 V of cleaning field over the background.
# Supply: 1200 toner resting on the roll in about 10 rows (2.9 mg/cm^2, about twice the
# space-charge limit of a uniform layer at 600 V), log-normal radii (median 3.2 um, sigma
# 0.15, 2-5 um), Q/M normal 20 +- 4 uC/g (q = (Q/M) m, the paper's scaling).
#
# Beyond the paper:
# - space charge: every toner's field on every other one with the images in the roll and in
#   the layered OPC (each disc a row of point charges along z, 6.4 um apart, the mean
#   diameter: 3D forces at contact, the line charge q / D far away);
# - adhesion (DMT, F = 2 pi w R* in contact) with w = 2e-5 J/m^2: 0.2 nN between two 3.2 um
#   toner, a few % of the 8.8 nN the 600 V drive puts on one, so that the supply's toner
#   leave the roll until the developed layer's own charge has cancelled the drive (with a
#   holding force F the supply stops once the layer leaves a field F / q);
# - Stokes air drag.
# Results: the developed mass per area on the image areas and the fog against time, with the
# space-charge limit of a uniform layer, in development.csv and development.png; what limits
# development on each image area (the field at the layer top, the fraction of the drive it
# cancels, the toner left on the roll) in summary.json development_limits.areas and
# development_areas.csv; the fate of every toner in fates.csv. SI units.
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
domain: {xmin: -0.4e-3, xmax: 0.4e-3, ymin: 0.0, ymax: 200.0e-6, periodic_x: true}
contact:
  normal: hertz
  damping: critical
  max_overlap_ratio: 0.35
  adhesion: {model: dmt, work_of_adhesion: 2.0e-5}   # J/m^2
forces:
  electrostatic:
    half_period: 200.0e-6
    gap: 200.0e-6
    v_charge: 700.0
    method: closed_form      # the exact field of the image's edges
    latent_image: {kind: areas, areas: [[-1.0e-4, 1.0e-4]]}
    photoconductor: {thickness: 20.0e-6, relative_permittivity: 3.0}
    v_high: 600.0            # a DC bias: v_high = v_low
    v_low: 600.0
    frequency: 2000.0
    duty: 0.3
    high_first: true
    periods: 1
  space_charge:
    depth: 6.4e-6          # m: one disc per mean toner diameter along z
    refresh_every: 8       # steps: the pair field evaluated every 8th step and kept in
    # between (each toner's own image force every step); kept 7 steps in this scene at 1e4
    # toner it is off by 8.7e-4 (rms) and 5.9e-3 (largest) of the rms field, and the step
    # costs under 2x of space charge off (benchmarks/space_charge_bench.py)
    # defaults: cutoff 20 um, tolerance 1e-4 per far source, image_force: true;
    # enabled: false keeps depth for the masses per area and turns the force off (with
    # refresh_every: null, which belongs to the force)
  drag:
    air_viscosity: 1.81e-5 # Pa s
particles:
  - kind: layer
    count: 1200
    radius_distribution: {distribution: lognormal, median: 3.2e-6, sigma: 0.15, min: 2.0e-6, max: 5.0e-6}
    material: toner
    surface_y: 200.0e-6
    side: below
    x_range: [-0.4e-3, 0.4e-3]
    charge_to_mass_distribution: {distribution: normal, mean: 0.02, std: 0.004, min: 0.004}
output:
  frames: 50
  image_width: 800
  fps: 25
