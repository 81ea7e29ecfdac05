"""What the robot senses during a run: sources of external values and of object frames.

A *source* publishes values that monitors read (``chest/drawer_joint``, ``robot/grip_force``,
``printer/detected``, ``dough/circularity``) and may estimate where objects are (the pose of
an object's root link).  The run loop knows sources only through :class:`Source`:

* the simulation's ground truth is one source (:class:`SceneTruth`): every object's joints,
  the robot's signals, and the true poses;
* a perception source (camera images to an object's pose or a shape's measurements) is
  another; it plugs in with no change to the run loop;
* a source may also publish named frames that are no object's link (:meth:`Source.frames`):
  :class:`NearestObstacles` gives ``obstacles/nearest_1`` ... from the scene's map of walls
  and furniture, the planes a mobile base keeps clear of.  Those follow the robot at every
  step; a source whose frames are a measurement a state acts on (the dough's ``dough/shape``,
  fitted to the camera's last clear view) says ``frames_per_state = True``, and the program
  reads them as they were when the state started (:meth:`Sensing.start_state`): a state's
  motions and its ``"current"`` targets are in one frame, which a new image in the middle of
  the state does not move.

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

__all__ = ["Source", "SceneTruth", "Sensing", "OffsetSource", "NearestObstacles", "OBSTACLE_FRAME_PREFIX"]

#: the frames :class:`NearestObstacles` publishes: obstacles/nearest_1, obstacles/nearest_2, ...
OBSTACLE_FRAME_PREFIX = "obstacles/nearest_"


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

    # optional: def frames(self) -> Mapping[str, Pose]: named frames that are no object's
    # link (static: zero velocity), e.g. obstacles/nearest_1; and frames_per_state = True
    # when the program reads them only as a state starts (module docstring)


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

    def summary(self) -> dict:
        """What the objects record of themselves for summary.json (a dough: its rolls and
        its shape at the end), by object; objects that record nothing are left out."""
        return {name: body.summary() for name, body in sorted(self.scene.objects.items()) if hasattr(body, "summary")}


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


class NearestObstacles:
    """The ``count`` nearest obstacle faces the base is in front of, as frames
    ``obstacles/nearest_1`` (nearest) to ``obstacles/nearest_<count>``: origin on the face's
    plane at floor height, x its outward normal, z up.  A program keeps the base's corners
    in front of their planes (``tpl_keep_clear``).

    The faces are the scene's map (:meth:`sim.scene.Scene.obstacle_faces`: walls and
    furniture, known a priori like an office's floor plan; the object the task acts on is
    not on it).  ``outline()`` gives the base's corners on the floor now.  A face is a
    candidate only if every corner is in front of its plane (or less than ``TOLERANCE``
    behind it, where a constraint pushes it back): a desk's front plane, extended, passes
    through the base of a robot standing beside the desk, and is no obstacle to it.
    Nor is a face farther than ``reach`` from every corner (the segment's distance): its
    plane, extended, would hold the base back in the open room (the before-point of a
    printer near a desk's end is 0.3 m from the plane of the desk's side, which is 2 m away).
    Candidates are ranked by the distance of the corners' centre to the face (the segment).
    Fewer candidates than ``count`` leave the rest as a plane 1000 m away (x = -1000, facing
    +x), which no constraint notices.  The ranking is redone at every update: a frame jumps
    from one face to the next as the base drives, and each constraint holds at every instant.
    """

    name = "obstacles"
    FAR = (np.array([-1000.0, 0.0, 0.0]), np.eye(3))
    TOLERANCE = 0.03  # [m]

    def __init__(self, faces: Sequence, outline: Callable[[], np.ndarray], count: int = 3, reach: float = 0.5):
        if count < 1:
            raise ValueError(f"count must be at least 1, got {count}")
        if not reach > 0:
            raise ValueError(f"reach must be positive, got {reach!r}")
        self.faces, self._outline, self.count, self.reach = list(faces), outline, int(count), float(reach)
        self._frames: dict = {}
        # the faces as arrays: one update ranks them all at once (it runs every control step;
        # face by face it cost 1.5 ms with 28 faces, five times the controller's step)
        self._centres = np.array([f.centre for f in self.faces], float).reshape(-1, 2)
        self._normals = np.array([f.normal for f in self.faces], float).reshape(-1, 2)
        self._tangents = np.column_stack((-self._normals[:, 1], self._normals[:, 0]))
        self._half = np.array([f.half_length for f in self.faces], float)
        self._poses = []  # each face's frame: origin on the floor, x its normal, z up
        for c, n2 in zip(self._centres, self._normals):
            n = np.array([n2[0], n2[1], 0.0])
            pose = (np.array([c[0], c[1], 0.0]), np.column_stack((n, np.cross([0.0, 0.0, 1.0], n), [0.0, 0.0, 1.0])))
            for a in pose:
                a.flags.writeable = False  # handed out at every update, never copied
            self._poses.append(pose)

    def _distances(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(signed distance to each face's plane, distance to each face's segment), (P, F)."""
        from sim.scene import face_distances  # here: sensing does not load the simulation

        return face_distances(points, self._centres, self._normals, self._half, self._tangents)

    def update(self, t: float) -> None:
        corners = np.atleast_2d(np.asarray(self._outline(), float))[:, :2]
        ranked: list = []
        if self.faces:
            signed, near = self._distances(corners)
            candidate = (signed.min(axis=0) > -self.TOLERANCE) & (near.min(axis=0) <= self.reach)
            from_centre = self._distances(corners.mean(axis=0, keepdims=True))[1][0]
            index = np.flatnonzero(candidate)
            ranked = list(index[np.argsort(from_centre[index], kind="stable")])
        frames = {}
        for i in range(self.count):
            frames[f"{OBSTACLE_FRAME_PREFIX}{i + 1}"] = self._poses[ranked[i]] if i < len(ranked) else self.FAR
        self._frames = frames

    def values(self) -> Mapping[str, float]:
        return {}

    def object_poses(self) -> Mapping[str, Pose]:
        return {}

    def frames(self) -> Mapping[str, Pose]:
        return self._frames


_NAN3 = np.full(3, np.nan)
_ZERO3 = np.zeros(3)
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
        self._frames: dict = {}
        self._held: dict = {}  # the frames_per_state sources' frames as the state started

    def update(self, t: float) -> None:
        values: dict = {}
        estimates: dict = {}
        frames: dict = {}
        for source in self.sources:
            source.update(t)
            values.update(source.values())
            estimates.update(source.object_poses())
            if hasattr(source, "frames"):
                frames.update(source.frames())
        self._values, self._estimates, self._frames = values, estimates, frames

    def start_state(self) -> None:
        """A state starts: hold the frames of the ``frames_per_state`` sources as they are
        now until the next state starts (module docstring)."""
        self._held = {name: pose for source in self.sources if getattr(source, "frames_per_state", False)
                      for name, pose in source.frames().items()}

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
        """``<object>/<link>`` as the robot believes it, or a frame a source publishes
        (module docstring)."""
        published = self._held[name] if name in self._held else self._frames.get(name)
        if published is not None:
            return published[0], published[1], _ZERO3, _ZERO3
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

