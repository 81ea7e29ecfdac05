# A robot the project does not ship: PAL Robotics TIAGo Pro (example-robot-data's tiago_pro
# model: an omnidirectional base on four wheels, a lifting torso, two 7-dof arms with
# parallel grippers).  Add it with
#
#     robohow kb add examples/tiago_pro.yaml
#
# and it reasons, plans and runs like a shipped robot: robohow run drawer --robot tiago_pro.
# The keys are the knowledge base's properties in snake case (ontology/platform_form.py,
# VOCABULARY.md "Platform models").  The numbers were measured in the simulation: the reach
# region by inverse kinematics over a grid, the gripper's opening table by closing it.
robot: tiago_pro
label: PAL Robotics TIAGo Pro
control_framework: robohow_qp
simulation_model: tiago_pro
urdf_path: tiago_pro_description/robots/tiago_pro.urdf
base_link_name: base_footprint
velocity_scale: 0.5
positioning_pole: 2.0
default_stiffness: 1000.0
contact_stiffness: 1500.0

components:
  - {name: right_arm, class: Arm, dof: 7, chain_root: torso_lift_link, chain_tip: gripper_right_base_link}
  - {name: left_arm, class: Arm, dof: 7}
  - {name: torso, class: Torso, dof: 1, joint_names: torso_lift_joint}
  - {name: base, class: OmnidirectionalBase}   # it may move sideways (no rh:tpl_no_lateral_motion)
  - name: right_gripper
    class: ParallelGripper
    dof: 1
    max_opening: 0.077
    master_joint: gripper_right_inner_finger_left_joint
    open_position: 0.0
    closed_position: 0.8028514559173916
    closed_width: 0.0064
    mimic_joints:                     # follower: [multiplier, offset] of the master
      gripper_right_finger_joint: [1, 0]
      gripper_right_fingertip_left_joint: [-1, 0]
      gripper_right_inner_finger_right_joint: [1, 0]
      gripper_right_outer_finger_right_joint: [1, 0]
      gripper_right_fingertip_right_joint: [-1, 0]
    squeezing_followers: [gripper_right_inner_finger_right_joint]
    opening_table: [[0, 0.0772], [0.2, 0.0624], [0.4, 0.0454], [0.6, 0.0266], [0.8028514559173916, 0.0064]]
    left_pad_links: [gripper_right_fingertip_left_link]
    right_pad_links: [gripper_right_fingertip_right_link]
    hand_joint: gripper_right_base_joint
    finger_force: 3.0
    pad_friction: 1.0
    close_speed: 0.5
    squeeze_speed: 0.5
  - {name: left_gripper, class: ParallelGripper, dof: 1, max_opening: 0.077}
  - {name: motor_effort, class: MotorEffortSensing, mounted_at: arm_joints,
     measurement_principle: arm joint efforts from motor currents}
  - {name: gripper_current, class: GripForceSensor, mounted_at: gripper_motor,
     measurement_principle: "grip force estimated from the gripper motor's current"}
  - {name: base_laser, class: LaserScanner, mounted_at: base}
  - {name: head_camera, class: RGBDCamera, mounted_at: head, image_width: 640, image_height: 480,
     vertical_field_of_view: 0.7853981633974483, camera_frame: tiago_pro_head_camera_frame}
  - ros_navigation                    # the knowledge base's navigation stack, shared with pr2 and tiago

frames:
  # the grasp centre 0.135 m out of the gripper base: the bar deep between the fingertips (at
  # 0.15 m it sat at their edge and slid out while pulling: 2 of 6 seeds; now 10 of 10)
  tool: {parent_link_name: gripper_right_base_link, z: 0.135, yaw: 3.141592653589793}
  hand: {parent_link_name: gripper_right_base_link}
  finger_left: {parent_link_name: gripper_right_fingertip_left_link, x: -0.0125, y: 0.035}
  finger_right: {parent_link_name: gripper_right_fingertip_right_link, x: -0.0125, y: 0.035}
  # the optical frame (z along the optical axis, x right, y down) of the front camera, whose
  # link has x forward and z up
  head_camera: {parent_link_name: head_front_camera_link, roll: -1.5707963267948966, yaw: -1.5707963267948966}

reach_region: {x: 0.78, y: -0.15, z: 0.818, depth: 0.12, width: 0.16, height: 0.06}
# the base's outline on the floor (its corners keep clear of walls and furniture): the
# collision box of base_link, 0.724 x 0.506 m
base_footprint: {x: 0.0, y: 0.0, z: 0.15, depth: 0.73, width: 0.51, height: 0.30}

home_posture:
  torso_lift_joint: 0.35
  arm_right_1_joint: -1.929
  arm_right_2_joint: -0.39
  arm_right_3_joint: 0.066
  arm_right_4_joint: -2.186
  arm_right_5_joint: 2.612
  arm_right_6_joint: -1.568
  arm_right_7_joint: 0.15
  arm_left_1_joint: 3.652
  arm_left_2_joint: -1.339
  arm_left_3_joint: 1.771
  arm_left_4_joint: -2.416
  arm_left_5_joint: -0.573
  arm_left_6_joint: -1.458
  arm_left_7_joint: 2.337
  head_1_joint: 0.0
  head_2_joint: -0.5
  gripper_right_inner_finger_left_joint: 0.0

joint_force_limits:
  torso_lift_joint: 2000
  arm_right_1_joint: 43
  arm_right_2_joint: 43
  arm_right_3_joint: 26
  arm_right_4_joint: 26
  arm_right_5_joint: 26
  arm_right_6_joint: 26
  arm_right_7_joint: 26
  arm_left_1_joint: 43
  arm_left_2_joint: 43
  arm_left_3_joint: 26
  arm_left_4_joint: 26
  arm_left_5_joint: 26
  arm_left_6_joint: 26
  arm_left_7_joint: 26
  gripper_right_inner_finger_left_joint: 3.0
  gripper_right_finger_joint: 3.0
  gripper_right_fingertip_left_joint: 3.0
  gripper_right_inner_finger_right_joint: 3.0
  gripper_right_outer_finger_right_joint: 3.0
  gripper_right_fingertip_right_joint: 3.0
  gripper_left_inner_finger_left_joint: 1.0
  gripper_left_finger_joint: 1.0
  gripper_left_fingertip_left_joint: 1.0
  gripper_left_inner_finger_right_joint: 1.0
  gripper_left_outer_finger_right_joint: 1.0
  gripper_left_fingertip_right_joint: 1.0
