"""The "open a drawer" scene: a robot at the origin and a chest of drawers in front of it.

:func:`build_drawer_scene` places the chest so that its closed handle centre
(``chest/handle_rest``) lies at a seed-random point of the robot's ``handle_reach`` box,
with a seed-random yaw of the chest within +-``max_yaw`` (default 10 deg) about facing the
robot (body x = world -x).  Same seed -> same scene.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

import numpy as np

from .bullet_robot import BulletRobot
from .chest import ChestBody, ChestModel, load_chest
from .robots import RobotDescription, robot_description
from .world import World

__all__ = ["DrawerScene", "build_drawer_scene", "DEFAULT_MAX_YAW"]

DEFAULT_MAX_YAW = np.deg2rad(10.0)  #: rad


@dataclass
class DrawerScene:
    """Result of :func:`build_drawer_scene`.

    Attributes
    ----------
    world, robot, chest:
        The world, the :class:`~sim.bullet_robot.BulletRobot` (at home posture) and the
        :class:`~sim.chest.ChestBody`.
    objects:
        ``{scene_name: chest}`` - object name -> body, as task programs name them
        (``chest`` for the shipped chest of drawers).
    seed:
        The seed the scene was drawn from.
    handle_position:
        World position [m] of the closed handle centre (= ``chest/handle_rest`` origin).
    chest_yaw_offset:
        Seed-random yaw [rad] of the chest relative to facing the robot squarely.
    """

    world: World
    robot: BulletRobot
    chest: ChestBody
    seed: int
    handle_position: np.ndarray
    chest_yaw_offset: float
    objects: Dict[str, ChestBody] = field(default_factory=dict)
    scene_name: str = "chest"

    def object_link_state(self, object_name: str, link: str
                          ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(pos, R, v_lin, w_ang)`` in world of link ``link`` of object ``object_name``."""
        try:
            obj = self.objects[object_name]
        except KeyError:
            raise KeyError(f"unknown object {object_name!r}; objects: {sorted(self.objects)}") from None
        return obj.link_state(link)

    def published_values(self) -> Dict[str, float]:
        """Scalar values a task program can read (external monitors), by name.

        ``<scene name>/drawer_joint`` (``chest/drawer_joint``): drawer opening [m];
        ``robot/grip_force``: the smaller of the two finger pads' normal forces on the
        handle [N] (a gripper's pad pressure sensing: positive only when both fingers
        press the handle).
        """
        contacts = self.robot.finger_contacts(self.chest.id, self.chest.link_index("handle"))
        return {f"{self.scene_name}/drawer_joint": self.chest.drawer_opening(),
                "robot/grip_force": min(contacts["finger_left"], contacts["finger_right"])}

    def step(self, n: int = 1) -> None:
        self.world.step(n)

    def render(self, world: Optional[World] = None, *, width: int = 320, height: int = 240) -> np.ndarray:
        """An RGB frame looking at the robot and the chest from the side (for run.gif)."""
        world = world or self.world
        target = 0.5 * (np.asarray(self.handle_position, float) + np.array([0.0, 0.0, 0.5]))
        return world.render_rgb(width, height, target=target, distance=1.6, yaw=-25.0, pitch=-20.0)


def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def build_drawer_scene(world: World, robot_description_or_name, *, seed: int,
                       chest_model: Optional[ChestModel] = None, scene_name: str = "chest",
                       max_yaw: float = DEFAULT_MAX_YAW) -> DrawerScene:
    """Build the drawer scene in ``world``.

    Parameters
    ----------
    world:
        A fresh :class:`~sim.world.World`.
    robot_description_or_name:
        A :class:`~sim.robots.RobotDescription` or a registry name (``"panda"``, ``"pr2"``).
    seed:
        Seeds ``numpy.random.default_rng``: handle point uniform in the reach box, then
        chest yaw offset uniform in ``[-max_yaw, max_yaw]``.
    chest_model:
        Defaults to ``ChestModel()`` (the shipped ``chest_of_drawers``); a knowledge-base
        object's model comes from :meth:`sim.chest.ChestModel.from_kb`.
    scene_name:
        The object's name in programs (its frames are ``<scene_name>/<link>``).
    """
    desc: RobotDescription = (robot_description(robot_description_or_name)
                              if isinstance(robot_description_or_name, str)
                              else robot_description_or_name)
    model = chest_model or ChestModel()
    rng = np.random.default_rng(int(seed))
    lo, hi = (np.asarray(v, float) for v in desc.handle_reach)
    handle = rng.uniform(lo, hi)              # robot base frame == world (base at origin)
    dyaw = float(rng.uniform(-max_yaw, max_yaw))

    robot = BulletRobot(world, desc)
    yaw = np.pi + dyaw                       # chest front (body x) faces the robot
    position = handle - _rz(yaw) @ model.handle_rest_position
    chest = load_chest(world, model, position=position, yaw=yaw)
    return DrawerScene(world=world, robot=robot, chest=chest, seed=int(seed),
                       handle_position=handle, chest_yaw_offset=dyaw,
                       objects={scene_name: chest}, scene_name=scene_name)
