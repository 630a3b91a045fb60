# yaml-language-server: $schema=../docs/user-guide/scene.schema.json
# Particle packing (Kim 2008, section 3.1, Table 1, Fig. 5).
#
# 149 glass-like particles of radii 0.01 m and 0.005 m fall under gravity into a vessel
# 0.2 m wide and settle into a bed. The paper does not say how the particles are poured or
# how many of each size; our choice: 50 large and 99 small (number fractions 0.34 / 0.66),
# placed at random without overlap, at rest, in the box x in [-0.1, 0.1] m, y in
# [0.02, 0.40] m above the floor (seed 1), and released at t = 0. All units SI.
name: packing
simulation:
  dt: 2.5e-6          # s (Table 1)
  end_time: 0.55      # s (section 3.1): 220,000 steps
  precision: float64
  seed: 1
materials:
  particle: {youngs_modulus: 4.9e9, poisson_ratio: 0.23, density: 2500.0}   # Pa, -, kg/m^3
  wall: {youngs_modulus: 3.9e9, poisson_ratio: 0.25, density: 2500.0}
friction:
  particle/particle: 0.25
  particle/wall: 0.17
vessel: {xmin: -0.1, xmax: 0.1, floor: 0.0, material: wall}
domain: {ymax: 0.42}
contact:
  normal: hertz        # Eqs. 26-28 (tangent stiffness in overlap form)
  damping: critical    # Eqs. 30-31
  tangential: true     # Eqs. 13-19, K_s = (G/E) K_n (Eq. 29)
  rotation: true
forces:
  gravity: [0.0, -9.81]  # m/s^2
particles:
  - kind: pour
    count: 149
    radii: [0.01, 0.005]      # m
    fractions: [0.34, 0.66]   # 50 large, 99 small
    material: particle
    region: [-0.1, 0.02, 0.1, 0.40]   # [xmin, ymin, xmax, ymax] m
output:
  frames: 110          # one every 5 ms
  timeseries_samples: 550
  image_width: 800
  fps: 25
