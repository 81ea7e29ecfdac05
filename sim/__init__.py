"""PyBullet simulation layer of robohow.

Modules:

* :mod:`sim.world` - :class:`~sim.world.World`, the physics connection (headless by default).
* :mod:`sim.platform` - :class:`~sim.platform.PlatformModel`, a robot as the knowledge base
  describes it (URDF, driven joints, base kind, generic frames, gripper, posture, reach).
* :mod:`sim.urdf` - URDF reading and the copies PyBullet loads (virtual base joints, feet).
* :mod:`sim.bullet_robot` - :class:`~sim.bullet_robot.BulletRobot`, a robot loaded in a
  world: a fixed, wheeled or floating base, joints driven by the controller's velocities.
* :mod:`sim.articulated` - any articulated object built from its knowledge-base model.
* :mod:`sim.scene` - the scene of a task: object kinds by class, placement by the seed.

Only PyBullet and URDF files are used here; the controller's kinematic model (pinocchio)
lives in :mod:`controller.kinematics`.
"""
