# A second office printer, smaller than the shipped one and with its own front: added with
#   robohow kb add examples/compact_printer.yaml
# and operated with
#   robohow run operate_printer --object compact_printer --robot pr2 --seed 1
# The picture of its front (compact_printer_front.png, next to this file) is its recognition
# model: kb add checks it and stores it, with the textured skin drawn from it, in the layer.
object: compact_printer
label: compact printer
description: A 0.38 m wide desk printer (NORDLYS Compact 38 w), its power button on the upper left of the front.
support_height: 0.60                   # the office's desks
refine_estimate_within: 1.3            # the camera re-estimates it down to 1.3 m, then stops looking
body: {width: 0.38, depth: 0.34, height: 0.22, mass: 8.0}        # the housing below the cover [m, kg]
printer:
  texture: compact_printer_front.png   # the front as the camera sees it, cover included (0.38 x 0.25 m)
  cover:  {thickness: 0.03, lip: 0.04, mass: 0.4, travel: 1.75, resistance: 0.3}   # [m, kg, rad, N m]
  tray:   {height: 0.07, width: 0.32, bottom: 0.02, mass: 0.6, travel: 0.22, resistance: 5.0,
           handle: {length: 0.12, thickness: 0.02, standoff: 0.04, friction: 1.0}}
  button: {side: left, inset: 0.05, drop: 0.045, radius: 0.014}  # from the left edge, below the seam
