"""What the robot senses during a run: sources of external values and of object frames.

A *source* publishes values that monitors read (``chest/drawer_joint``, ``robot/grip_force``,
``printer/detected``, ``dough/circularity``) and may estimate where objects are (the pose of
an object's root link).  The run loop knows sources only through :class:`Source`:

* the simulation's ground truth is one source (:class:`SceneTruth`): every object's joints,
  the robot's signals, and the true poses;
* a perception source (camera images to an object's pose or a shape's measurements) is
  another; it plugs in with no change to the run loop.

:class:`Sensing` merges them, later sources over earlier ones.  A program's frame
``<object>/<link>`` is then the link as the robot believes it: the true pose of the link
relative to its object's root, carried by the root pose the last source estimated
(T_link = T_root_est · T_root⁻¹ · T_link).  A robot that acts on an estimate that is off
by a few centimetres goes a few centimetres off: it acts on what it senses.  An object a
source tracks but has not found yet has no frame: its links read NaN (expressions on it are
unknown, and a program must not act on them before a monitor says it was found).
"""
from __future__ import annotations

from typing import Callable, Mapping, Optional, Protocol, Sequence, Tuple

import numpy as np

Pose = Tuple[np.ndarray, np.ndarray]  # world position (3,), rotation (3, 3)
LinkState = Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # position, rotation, v, ω

__all__ = ["Source", "SceneTruth", "Sensing", "OffsetSource"]


class Source(Protocol):
    """A publisher of external values and object pose estimates."""

    name: str

    def update(self, t: float) -> None:
        """Take new measurements at simulated time ``t`` [s] (called once per control step)."""

    def values(self) -> Mapping[str, float]:
        """The external values it publishes now, by name."""

    def object_poses(self) -> Mapping[str, Optional[Pose]]:
        """Its current estimates of objects' root poses, by object (scene) name; ``None``
        for an object it tracks but has not found yet (the robot does not know where it is)."""


class SceneTruth:
    """The simulation's ground truth as a source: object joints and latches, robot signals,
    and the objects' true root poses."""

    name = "simulation"

    def __init__(self, scene):
        self.scene = scene
        self._values: dict = {}

    def update(self, t: float) -> None:
        self._values = {**self.scene.object_values(), **self.scene.robot_signals()}

    def values(self) -> Mapping[str, float]:
        return self._values

    def object_poses(self) -> Mapping[str, Pose]:
        return {name: body.link_pose(body.model.root) for name, body in self.scene.objects.items()}


class OffsetSource:
    """Reports one object displaced by a fixed offset from where it is (a biased pose
    estimate): what a perception error does to a run, in tests and in benchmarks."""

    def __init__(self, truth: SceneTruth, obj: str, offset: Sequence[float], name: str = "offset"):
        self.truth, self.obj, self.name = truth, obj, name
        self.offset = np.asarray(offset, float)

    def update(self, t: float) -> None:
        pass

    def values(self) -> Mapping[str, float]:
        return {}

    def object_poses(self) -> Mapping[str, Pose]:
        P, R = self.truth.object_poses()[self.obj]
        return {self.obj: (P + self.offset, R)}


_NAN3 = np.full(3, np.nan)
_UNKNOWN: LinkState = (_NAN3, np.full((3, 3), np.nan), _NAN3, _NAN3)


class Sensing:
    """The sources of one run, merged (later over earlier), and the object frames they imply.

    ``link_state(frame)`` gives the true state of ``<object>/<link>``; ``root_pose(object)``
    the true root pose the estimates are relative to.
    """

    def __init__(self, sources: Sequence[Source], link_state: Callable[[str], LinkState],
                 root_pose: Callable[[str], Pose]):
        self.sources = list(sources)
        self._link_state = link_state
        self._root_pose = root_pose
        self._values: dict = {}
        self._estimates: dict = {}

    def update(self, t: float) -> None:
        values: dict = {}
        estimates: dict = {}
        for source in self.sources:
            source.update(t)
            values.update(source.values())
            estimates.update(source.object_poses())
        self._values, self._estimates = values, estimates

    @property
    def values(self) -> Mapping[str, float]:
        return self._values

    def diagnostics(self) -> dict:
        """What the sources record against the simulation's truth (an estimate's error):
        for the trace, never for the program."""
        out: dict = {}
        for source in self.sources:
            if hasattr(source, "diagnostics"):
                out.update(source.diagnostics())
        return out

    def frame(self, name: str) -> LinkState:
        """``<object>/<link>`` as the robot believes it (module docstring)."""
        P, R, v, w = self._link_state(name)
        obj = name.partition("/")[0]
        if obj not in self._estimates:
            return P, R, v, w
        est = self._estimates[obj]
        if est is None:  # tracked, not found yet
            return _UNKNOWN
        P_true, R_true = self._root_pose(obj)
        if est[0] is P_true:
            return P, R, v, w
        R_err = est[1] @ R_true.T  # the estimate's error, applied to every link of the object
        return est[0] + R_err @ (P - P_true), R_err @ R, R_err @ v, R_err @ w

