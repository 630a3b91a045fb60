# Development curve: developed mass per area on the image areas against the DC bias of the
# roll, with and without space charge (docs/physics/space_charge.md). Base:
# configs/toner_space_charge.yaml (its 200 um solid areas on the 700 V OPC, the dielectric
# layer, a supply of about 10 rows) shortened to 1200 toner over 2 image periods (0.8 mm) and
# 500 us; the roll's DC bias is swept (v_high = v_low in each run).
# forces.space_charge.enabled: false keeps the depth D for the masses per area.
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
  - domain.xmin=-4.0e-4
  - domain.xmax=4.0e-4
  - particles.0.x_range=[-4.0e-4, 4.0e-4]
  - forces.electrostatic.periods=1
  - forces.space_charge.refresh_every=null   # every step (and valid with enabled: false)
runs:   # V: the DC bias of the roll, with and without space charge
  - {forces.electrostatic.v_high: 200.0, forces.electrostatic.v_low: 200.0, forces.space_charge.enabled: true}
  - {forces.electrostatic.v_high: 400.0, forces.electrostatic.v_low: 400.0, forces.space_charge.enabled: true}
  - {forces.electrostatic.v_high: 600.0, forces.electrostatic.v_low: 600.0, forces.space_charge.enabled: true}
  - {forces.electrostatic.v_high: 800.0, forces.electrostatic.v_low: 800.0, forces.space_charge.enabled: true}
  - {forces.electrostatic.v_high: 200.0, forces.electrostatic.v_low: 200.0, forces.space_charge.enabled: false}
  - {forces.electrostatic.v_high: 400.0, forces.electrostatic.v_low: 400.0, forces.space_charge.enabled: false}
  - {forces.electrostatic.v_high: 600.0, forces.electrostatic.v_low: 600.0, forces.space_charge.enabled: false}
  - {forces.electrostatic.v_high: 800.0, forces.electrostatic.v_low: 800.0, forces.space_charge.enabled: false}
outputs:
  - development.image_area.mass_per_area_kg_m2
  - development.image_area.count
  - development.fog.mass_per_area_kg_m2
  - development.fog.count
  - development.in_flight.count
  - development.on_roll.count
  - development_limits.limit_v_high_kg_m2
plot:
  x: forces.electrostatic.v_high
  y: development.image_area.mass_per_area_kg_m2
  series: forces.space_charge.enabled
