# A bedside cabinet: a small chest of drawers with one top drawer, in the short YAML form.
# Add it with `robohow kb add examples/bedside_cabinet.yaml` (lengths in m, mass in kg, force in N).
object: bedside_cabinet
class: ChestOfDrawers
label: bedside cabinet
description: A 0.45 m wide bedside cabinet with a top drawer on a prismatic joint (5 N resistance) and a short bar handle.
scene_name: cabinet
support_height: 0.35       # on a 0.35 m stand: its handle at 0.82 m, in the arms' reach
body:   {width: 0.45, depth: 0.35, height: 0.55, wall_thickness: 0.018}
drawer: {height: 0.12, clearance: 0.004, mass: 1.2, travel: 0.25, resistance: 5.0}
handle: {length: 0.12, thickness: 0.02, standoff: 0.045, friction: 1.0}
