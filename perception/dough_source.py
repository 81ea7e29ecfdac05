"""A sensing source that watches the dough: a camera above the table, its outline's ellipse.

:class:`DoughVisionSource` plugs into the run loop's sources (``planner.sensing``).  Every
``period`` seconds of simulated time it takes an image and measures the dough's outline
(:func:`perception.dough_vision.measure_outline`) on the table plane raised by half the
dough's mean thickness, which it takes as its known volume over the measured area (one
correction after a first fit).  The pixels the robot's own body and the tool it holds
cover (a self-filter: ``render`` gives them) are no dough; when the outline comes near
them the robot may hide part of it, and there is no measurement.

What it publishes (``<dough>`` is the object's scene name): ``<dough>/circularity`` (minor
over major axis), ``<dough>/major`` and ``<dough>/minor`` [m], ``<dough>/orientation``
[rad], ``<dough>/area`` [m²] of the last clear view (NaN before the first), and
``<dough>/clear_views``: how many images in a row have measured it (0 while the robot is in
the way).  A program waits on ``clear_views`` for a fresh measurement before it decides
(``circular``) and rolls again.

The frame ``<dough>/shape`` is the last measurement's: origin at the ellipse's centre on
the table, x along the minor axis (where the next roll goes), y along the major axis
(:func:`sim.dough_scene.shape_frame`).  It changes only on a clear view, and a program reads
it as it was when a state started (``frames_per_state``: ``planner.sensing``): a state that
rolls, lifts or goes back keeps one frame even when the camera gets a clear view in the
middle of it.  (It did: TALOS' two hands, back near its body after a roll, left the dough
clear, the frame turned with the new outline, and the pin, kept where it was along the old
roll line, lurched 5 cm in a tenth of a second.)  Before the first measurement the frame is
unknown (NaN).

Every image is logged with the truth's outline beside it (for the record only).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, List, Mapping, Optional, Tuple

import numpy as np

from .camera import CameraIntrinsics, Pose
from .dough_vision import DoughMeasurement, measure_outline

__all__ = ["DoughVisionSource", "DoughLook", "OVERHEAD_ROTATION"]

#: a camera above a table looking straight down (OpenCV axes): optical z = -world z, image
#: down (y) = -world x, image right (x) = -world y, so image up points away from the robot
OVERHEAD_ROTATION = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
OVERHEAD_ROTATION.flags.writeable = False

_NAN_FRAME = (np.full(3, np.nan), np.full((3, 3), np.nan))


@dataclass(frozen=True)
class DoughLook:
    """One image: when, whether it measured the dough, the measurement and the truth."""

    t: float
    measured: bool
    seconds: float
    measurement: Optional[DoughMeasurement] = None
    truth: Optional[dict] = None  # major, minor, circularity [m, m, -] of the model then

    def as_dict(self) -> dict:
        out = {"t": round(self.t, 3), "measured": self.measured, "seconds": round(self.seconds, 4)}
        if self.measurement is not None:
            m = self.measurement
            out.update(major_m=round(m.major, 5), minor_m=round(m.minor, 5), circularity=round(m.circularity, 4),
                       orientation_deg=round(math.degrees(m.orientation), 2), area_m2=round(m.area, 6))
        if self.truth is not None:
            out["truth"] = {k: round(v, 5) for k, v in self.truth.items()}
            if self.measurement is not None:
                out["axis_error_m"] = round(max(abs(self.measurement.major - self.truth["major"]),
                                                abs(self.measurement.minor - self.truth["minor"])), 5)
        return out


class DoughVisionSource:
    """The camera above the table as a source (module docstring).

    ``render()`` gives the image and the mask of the pixels the robot covers; ``truth()``
    the model's outline (``major``, ``minor``, ``circularity``; for the record only);
    ``table_height`` [m] the top; ``volume`` [m³] the dough's (known: it does not change)."""

    frames_per_state = True  # dough/shape: read as a state starts (module docstring)

    def __init__(self, obj: str, intrinsics: CameraIntrinsics, camera_pose: Pose,
                 render: Callable[[], Tuple[np.ndarray, np.ndarray]], *, table_height: float, volume: float,
                 truth: Callable[[], dict], period: float = 0.5, name: str = "dough_vision"):
        if not period > 0:
            raise ValueError(f"period must be positive, got {period!r}")
        if not volume > 0:
            raise ValueError(f"volume must be positive, got {volume!r}")
        self.obj, self.name = obj, name
        self.intrinsics, self.camera_pose = intrinsics, camera_pose
        self._render, self._truth = render, truth
        self.table_height, self.volume, self.period = float(table_height), float(volume), float(period)
        self.measurement: Optional[DoughMeasurement] = None
        self.clear_views = 0
        self.log: List[DoughLook] = []
        self._frame = _NAN_FRAME
        self._next = 0.0

    def measure(self, rgb: np.ndarray, occluders: np.ndarray) -> Optional[DoughMeasurement]:
        """The outline in one image, on the plane at half the dough's mean thickness."""
        m = measure_outline(rgb, self.intrinsics, self.camera_pose, self.table_height, occluders=occluders)
        if m is None or not m.area > 0:
            return None
        half = 0.5 * self.volume / m.area
        return measure_outline(rgb, self.intrinsics, self.camera_pose, self.table_height + half, occluders=occluders)

    def update(self, t: float) -> None:
        if t + 1e-9 < self._next:
            return
        self._next = t + self.period
        c0 = time.perf_counter()
        rgb, occluders = self._render()
        m = self.measure(rgb, occluders)
        seconds = time.perf_counter() - c0
        if m is None:
            self.clear_views = 0
        else:
            from sim.dough_scene import shape_frame

            self.clear_views += 1
            self.measurement = m
            self._frame = shape_frame(np.array([m.centre[0], m.centre[1], self.table_height]), m.orientation)
        self.log.append(DoughLook(t, m is not None, seconds, m, self._truth()))

    def values(self) -> Mapping[str, float]:
        m, o = self.measurement, self.obj
        if m is None:
            nan = math.nan
            return {f"{o}/circularity": nan, f"{o}/major": nan, f"{o}/minor": nan, f"{o}/orientation": nan,
                    f"{o}/area": nan, f"{o}/clear_views": 0.0}
        return {f"{o}/circularity": m.circularity, f"{o}/major": m.major, f"{o}/minor": m.minor,
                f"{o}/orientation": m.orientation, f"{o}/area": m.area, f"{o}/clear_views": float(self.clear_views)}

    def object_poses(self) -> Mapping[str, Optional[tuple]]:
        return {}

    def frames(self) -> Mapping[str, tuple]:
        return {f"{self.obj}/shape": self._frame}

    def summary(self) -> dict:
        """What summary.json records: every image, the time per image, the largest axis error."""
        measured = [r for r in self.log if r.measured]
        errors = [r.as_dict().get("axis_error_m") for r in measured]
        errors = [e for e in errors if e is not None]
        ms = [1e3 * r.seconds for r in self.log]
        return {"images": len(self.log), "measured": len(measured),
                "last_circularity": round(measured[-1].measurement.circularity, 4) if measured else None,
                "ms_per_image_p50": round(float(np.median(ms)), 2) if ms else None,
                "axis_error_max_m": round(max(errors), 5) if errors else None,
                "log": [r.as_dict() for r in self.log]}
