# A chest of three drawers; the tasks act on the middle one, whose handle is off centre.
# Add it with `robohow kb add examples/three_drawer_chest.yaml` (lengths in m, mass in kg, force in N),
# then `robohow run open_drawer --object three_drawer_chest --robot panda`;
# `--part three_drawer_chest_top_drawer` opens the top one instead.
object: three_drawer_chest
label: chest of three drawers
description: A 0.60 m wide chest of three drawers standing on a 0.39 m plinth; the middle drawer's handle sits 12 cm off centre.
scene_name: chest3
support_height: 0.39
body: {width: 0.60, depth: 0.45, height: 0.78, wall_thickness: 0.018}
drawers:
  - {name: top, height: 0.2, clearance: 0.004, mass: 1.6, travel: 0.30, resistance: 6.0,
     handle: {length: 0.16, thickness: 0.02, standoff: 0.045, friction: 1.0}}
  - {name: middle, height: 0.2, clearance: 0.004, mass: 1.6, travel: 0.30, resistance: 6.0,
     handle: {length: 0.12, thickness: 0.02, standoff: 0.045, friction: 1.0, offset: 0.12}}
  - {name: bottom, height: 0.2, clearance: 0.004, mass: 1.6, travel: 0.30, resistance: 6.0,
     handle: {length: 0.16, thickness: 0.02, standoff: 0.045, friction: 1.0}}
target: middle
