# Press the drawer's front panel beside the handle with 5 N (physical interaction), then hold.
robohow: 1
name: press_drawer_front
description: >
  Approach the drawer front beside the handle with the gripper closed, then push on the
  panel with a 5 N force set-point (the drawer is closed: the panel is a wall).
primitives:
  tool_point: {object_frame: robot/tool, entity: {type: point, x: 0, y: 0, z: 0}}
  tool_x: {object_frame: robot/tool, entity: {type: versor, x: 1, y: 0, z: 0}}
  tool_z: {object_frame: robot/tool, entity: {type: versor, x: 0, y: 0, z: 1}}
  finger_left: {object_frame: robot/finger_left, entity: {type: point, x: 0, y: 0, z: 0}}
  finger_right: {object_frame: robot/finger_right, entity: {type: point, x: 0, y: 0, z: 0}}
  # the front panel: 6 cm behind the handle bar centre (standoff + half the bar), normal out of the drawer
  panel: {object_frame: chest/handle, entity: {type: plane, origin: [-0.06, 0, 0], normal: [1, 0, 0]}}
  handle_y: {object_frame: chest/handle, entity: {type: line, origin: [0, 0, 0], direction: [0, 1, 0]}}
  handle_z: {object_frame: chest/handle, entity: {type: line, origin: [0, 0, 0], direction: [0, 0, 1]}}
  handle_x_dir: {object_frame: chest/handle, entity: {type: versor, x: 1, y: 0, z: 0}}
  handle_y_dir: {object_frame: chest/handle, entity: {type: versor, x: 0, y: 1, z: 0}}
  inward: {object_frame: chest/handle, entity: {type: versor, x: -1, y: 0, z: 0}}
expressions:
  gap: {type: point_plane_distance, p1: panel, p2: tool_point}
  vertical: {type: point_on_line_projection, p1: handle_y, p2: tool_point}
  along_bar: {type: point_on_line_projection, p1: handle_z, p2: tool_point}
  normal_vs_x: {type: versor_versor_angle, p1: tool_x, p2: handle_x_dir}
  normal_vs_y: {type: versor_versor_angle, p1: tool_x, p2: handle_y_dir}
  approach: {type: versor_versor_angle, p1: tool_z, p2: inward}
  finger_distance: {type: point_point_distance, p1: finger_left, p2: finger_right}
  joints: {type: joint, joint: "*"}
constraints:
  joint_limits: {expression: joints, behaviour: position_limit, lower: limit, upper: limit}
  centring: {expression: joints, behaviour: positioning, target: centre, specification: 0.5, weight: 0.1}
  to_gap: {expression: gap, behaviour: positioning, target: 0.03,
           trajectory: {type: trapezoidal, max_velocity: 0.05, max_acceleration: 0.1}}
  beside_handle: {expression: along_bar, behaviour: positioning, target: 0.14,
                  trajectory: {type: trapezoidal, max_velocity: 0.08, max_acceleration: 0.2}}
  level: {expression: vertical, behaviour: positioning, target: 0.0,
          trajectory: {type: trapezoidal, max_velocity: 0.08, max_acceleration: 0.2}}
  normal_x: {expression: normal_vs_x, behaviour: positioning, target: 1.5707963}
  normal_y: {expression: normal_vs_y, behaviour: positioning, target: 1.5707963}
  into_drawer: {expression: approach, behaviour: positioning, target: 0.0, weight: 10}
  closed: {expression: finger_distance, behaviour: positioning, target: 0.0}
  press: {expression: gap, behaviour: physical_interaction, force: -5.0, specification: 5.0,
          trajectory: {type: trapezoidal, max_velocity: 5.0, max_acceleration: 20.0}}
  at_most_20N: {expression: gap, behaviour: force_limit, lower: -20.0}
monitors:
  near: {type: expression, expression: gap, variable: POS, comparison: IN_INTERVAL, lower: 0.027, upper: 0.033, event: near}
  held: {type: external, variable: state_time, comparison: GREATER, lower: 6.0, event: done}
tasks:
  approach:
    safety: [joint_limits]
    primary: [to_gap, beside_handle, level, normal_x, normal_y, closed]
    auxiliary: [into_drawer, centring]
    monitors: [near]
  press:
    safety: [joint_limits, at_most_20N]
    primary: [press, beside_handle, level, normal_x, normal_y, closed]
    auxiliary: [into_drawer, centring]
    monitors: [held]
states:
  approach: {task: approach, timeout: 15, transitions: {near: press}}
  press: {task: press, timeout: 10, transitions: {done: success}}
initial: approach
success: [success]
failure: [failure]
