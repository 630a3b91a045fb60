# Development curve: developed mass per area on the image areas against the bias, with and
# without space charge (docs/physics/space_charge.md). Base: configs/toner_space_charge.yaml
# shortened to 1200 toner over 4 image periods (1.6 mm) and one period of the roll voltage
# (500 us); the +V part of the roll voltage (v_high, 0.3 of the period) is swept, the -300 V
# part kept. forces.space_charge.enabled: false keeps the depth D for the masses per area.
#
#   python -m taichi_dem.sweep configs/sweeps/toner_space_charge_bias.yaml
#
# writes renders/sweeps/toner_space_charge_bias/: sweep.csv, sweep.png (one line per
# space-charge setting) and runs/<run id>/ (each run's outputs, development.png included).
base: ../toner_space_charge.yaml
set:
  - output.png=false
  - output.video=false
  - output.fps=null
  - particles.0.count=1200
  - domain.xmin=-8.0e-4
  - domain.xmax=8.0e-4
  - particles.0.x_range=[-8.0e-4, 8.0e-4]
  - forces.electrostatic.periods=1
  - forces.space_charge.refresh_every=null   # every step (and valid with enabled: false)
grid:
  forces.electrostatic.v_high: [300.0, 600.0, 900.0, 1200.0, 1500.0]   # V
  forces.space_charge.enabled: [true, false]
outputs:
  - development.image_area.mass_per_area_kg_m2
  - development.image_area.count
  - development.fog.mass_per_area_kg_m2
  - development.fog.count
  - development.in_flight.count
  - development.on_roll.count
  - development_limits.limit_mean_bias_kg_m2
  - development_limits.limit_v_high_kg_m2
plot:
  x: forces.electrostatic.v_high
  y: development.image_area.mass_per_area_kg_m2
  series: forces.space_charge.enabled
