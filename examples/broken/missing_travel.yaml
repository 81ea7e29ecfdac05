# BROKEN: drawer.travel is missing, and handle.standof is a misspelt key.
object: cabinet_without_travel
scene_name: cabinet_without_travel
body:   {width: 0.45, depth: 0.35, height: 0.55, wall_thickness: 0.018}
drawer: {height: 0.12, clearance: 0.004, mass: 1.2, resistance: 5.0}
handle: {length: 0.12, thickness: 0.02, standof: 0.045, friction: 1.0}
