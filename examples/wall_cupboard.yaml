# A wall cupboard with a door hinged on its left (as one faces it) and a vertical bar handle
# near the free edge. Add it with `robohow kb add examples/wall_cupboard.yaml`, then
# `robohow run open_door --object wall_cupboard --robot panda` (lengths in m, angles in rad).
object: wall_cupboard
label: wall cupboard
description: A 0.40 m wide cupboard hung 0.55 m above the floor, its door on a left hinge (1 N m of friction, 1 N m s/rad of damping) with a vertical bar handle 5 cm from the free edge.
scene_name: cupboard
support_height: 0.55
body: {width: 0.40, depth: 0.32, height: 0.55, wall_thickness: 0.018}
door: {hinge: left, thickness: 0.018, mass: 1.2, travel: 1.9, resistance: 1.0, damping: 1.0,
       handle: {length: 0.14, thickness: 0.02, standoff: 0.04, friction: 1.0, offset: 0.05, height: 0.27}}
