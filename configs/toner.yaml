# yaml-language-server: $schema=../docs/user-guide/scene.schema.json
# Mono-component non-contact development (Kim 2008, section 3.2, Table 2, Figs. 7-11).
#
# Geometry (Fig. 7, Fig. 10): the photoconductor (OPC) surface is the wall y = 0, the
# development roll the wall y = h = 200 um. The region is periodic in x with period 2 L =
# 400 um (x in [-L, L)); the image area is |x| < b = 30 um, at 0 V; the rest of the OPC is
# charged to V_ch = 500 V (Eqs. 32-33, 50 Fourier terms).
#
# Roll voltage (Fig. 8): 2 kHz square wave, duty 0.3. Each period STARTS with the +1200 V
# part (0.3 of the period, 150 us; toner is pushed towards the OPC) and ends with -300 V
# (350 us; toner over the charged, non-image OPC is pulled back, toner inside the image
# area stays in the potential well of the 0 V image).
#
# Toner: positive charge (the polarity of the charged OPC), Q/M = 20 uC/g = 0.02 C/kg,
# q = (Q/M) m. 45 toner, 23 of radius 4 um and 22 of radius 2.5 um (number fractions
# 0.51/0.49), in one row resting on the roll surface (tops touching y = h), in random
# order, spread evenly over the whole period. Only the electric force acts on the toner
# (no gravity, no air drag), as in the paper. All units SI.
name: toner
simulation:
  dt: 1.0e-8            # s (Table 2)
  precision: float64
  seed: 7
materials:
  toner: {youngs_modulus: 4.9e+6, poisson_ratio: 0.23, density: 1100.0}
  surface: {youngs_modulus: 3.9e+7, poisson_ratio: 0.25, density: 1100.0}
friction:
  toner/toner: 2.5e-3
  toner/surface: 1.7e-3
walls:
  - {name: opc, kind: halfplane, point: [0.0, 0.0], normal: [0.0, 1.0], material: surface}
  - {name: roll, kind: halfplane, point: [0.0, 200.0e-6], normal: [0.0, -1.0], material: surface}
domain: {xmin: -200.0e-6, xmax: 200.0e-6, ymin: 0.0, ymax: 200.0e-6, periodic_x: true}
contact:
  normal: hertz
  damping: critical
  max_overlap_ratio: 0.3   # soft toner lands at ~5 m/s: overlaps reach ~25% of R*
forces:
  electrostatic:
    half_period: 200.0e-6   # L, m
    image_half_width: 30.0e-6  # b, m
    gap: 200.0e-6           # h, m
    v_charge: 500.0         # V
    n_terms: 50
    method: recurrence
    v_high: 1200.0          # V
    v_low: -300.0           # V
    frequency: 2000.0       # Hz
    duty: 0.3
    high_first: true
    periods: 1              # one period = 500 us = 50,000 steps
particles:
  - kind: layer
    count: 45
    radii: [4.0e-6, 2.5e-6]
    fractions: [0.51, 0.49]
    material: toner
    surface_y: 200.0e-6
    side: below
    x_range: [-200.0e-6, 200.0e-6]
    charge_to_mass: 0.02    # C/kg (20 uC/g)
output:
  frames: 100
  timeseries_samples: 500
  image_width: 800
  fps: 20
