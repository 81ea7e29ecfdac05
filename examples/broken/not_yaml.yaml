# BROKEN: not YAML - the body mapping opened on line 4 is never closed (a syntax error).
object: broken_cabinet
scene_name: broken
body:   {width: 0.45, depth: 0.35, height: 0.55, wall_thickness: 0.018
drawer: {height: 0.12, clearance: 0.004, mass: 1.2, travel: 0.25, resistance: 5.0}
handle: {length: 0.12, thickness: 0.02, standoff: 0.045, friction: 1.0}
