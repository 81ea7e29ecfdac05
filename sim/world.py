"""PyBullet world: connection, gravity, ground plane, stepping, rendering.

Every PyBullet call in :mod:`sim` passes ``physicsClientId`` explicitly, so several
:class:`World` instances can coexist in one process (each is its own physics server).
"""
from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from typing import Iterator, Sequence

import numpy as np

__all__ = ["World", "quiet_stdout", "GRAVITY", "LoadError", "NoDisplayError"]

GRAVITY = (0.0, 0.0, -9.81)  #: m/s^2, set explicitly (PyBullet's default is zero gravity)


def _c_fflush() -> None:
    global _LIBC
    try:
        if _LIBC is None:
            try:
                _LIBC = ctypes.CDLL("libc.so.6")
            except OSError:  # pragma: no cover - non-glibc platform
                _LIBC = ctypes.CDLL(None)
        _LIBC.fflush(None)
    except Exception:  # pragma: no cover
        pass


_LIBC = None


@contextlib.contextmanager
def quiet_stdout(*, stderr: bool = False) -> Iterator[None]:
    """Silence C-level stdout (file descriptor 1) inside the block.

    PyBullet's URDF loader prints ``b3Warning`` / ``No inertial data`` lines from C,
    which Python-level redirection cannot catch.  fd 1 (and fd 2 with ``stderr=True``) is
    duplicated to /dev/null and restored afterwards.  Python's ``sys.stdout`` and the C
    stdio buffers are flushed on entry and exit, so nothing printed outside the block is
    lost and nothing printed inside leaks out later.
    """
    fds = (1, 2) if stderr else (1,)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # pragma: no cover - exotic stream replacements
            pass
    _c_fflush()
    saved = []
    try:
        for fd in fds:
            saved.append((fd, os.dup(fd)))
    except OSError:  # pragma: no cover - no fd 1 (e.g. some embedded interpreters)
        for _, s in saved:
            os.close(s)
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd, _ in saved:
            os.dup2(devnull, fd)
        yield
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:  # pragma: no cover
                pass
        _c_fflush()
        for fd, s in saved:
            os.dup2(s, fd)
            os.close(s)
        os.close(devnull)


# pybullet prints "pybullet build time: ..." (to stderr, from C) when first imported.
with quiet_stdout(stderr=True):
    import pybullet as p  # noqa: E402
    import pybullet_data  # noqa: E402


class LoadError(RuntimeError):
    """PyBullet refused a URDF (the message names the file)."""


class NoDisplayError(RuntimeError):
    """A GUI was asked for where there is no display."""


class World:
    """One PyBullet physics server with gravity and a ground plane.

    Parameters
    ----------
    gui:
        ``False`` (default) connects headless (``p.DIRECT``); ``True`` opens a window
        (``p.GUI``; only one GUI connection per process is possible).
    time_step:
        Physics step [s], default 1/240 s (PyBullet's default, which its contact and
        motor parameters are tuned for).
    gravity:
        Gravity vector [m/s^2], default (0, 0, -9.81).
    ground:
        Load ``pybullet_data/plane.urdf`` at z = 0 (body id in :attr:`plane_id`).
    visual_shapes:
        ``False`` loads every URDF without its visual shapes (``URDF_IGNORE_VISUAL_SHAPES``):
        a world that is never rendered (a kinematic dry run) saves their loading, most of
        a URDF's load time for meshed robots (1 s of 1.03 s for the panda).
    """

    def __init__(
        self,
        *,
        gui: bool = False,
        time_step: float = 1.0 / 240.0,
        gravity: Sequence[float] = GRAVITY,
        ground: bool = True,
        visual_shapes: bool = True,
    ) -> None:
        if gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            # PyBullet's GUI would print "cannot connect to X server" and exit the process
            raise NoDisplayError("--gui needs a display (DISPLAY is not set); run headless without --gui")
        with quiet_stdout():
            self.client: int = p.connect(p.GUI if gui else p.DIRECT)
        if self.client < 0:
            raise RuntimeError("could not connect to PyBullet")
        self.gui = bool(gui)
        self._load_flags = 0 if visual_shapes else p.URDF_IGNORE_VISUAL_SHAPES
        self.time_step = float(time_step)
        self._steps = 0
        self._time = 0.0  # [s] simulated before the last change of time step
        self._steps_at_change = 0
        self._pre_step: list = []
        cid = self.client
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(*[float(g) for g in gravity], physicsClientId=cid)
        p.setTimeStep(self.time_step, physicsClientId=cid)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
        if gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=cid)
        self.plane_id: int | None = None
        if ground:
            with quiet_stdout():
                self.plane_id = p.loadURDF("plane.urdf", physicsClientId=cid)
        self._closed = False

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        """Advance the physics by ``n`` steps of :attr:`time_step` seconds, calling the
        pre-step callbacks (:meth:`add_pre_step`) before each."""
        hooks = self._pre_step
        for _ in range(int(n)):
            for hook in hooks:
                hook()
            p.stepSimulation(physicsClientId=self.client)
        self._steps += int(n)

    def add_pre_step(self, hook) -> None:
        """Call ``hook()`` before every physics step (a spring's force: PyBullet clears
        external forces after each step)."""
        self._pre_step.append(hook)

    def set_time_step(self, time_step: float) -> None:
        """Step the physics by ``time_step`` [s] from now on (a legged robot on one sole
        needs finer steps than on both); :attr:`time` keeps counting."""
        time_step = float(time_step)
        if time_step == self.time_step:
            return
        self._time = self.time
        self._steps_at_change = self._steps
        self.time_step = time_step
        p.setTimeStep(time_step, physicsClientId=self.client)

    @property
    def time(self) -> float:
        """Simulated time [s] since the world was created (the steps times their time step)."""
        return self._time + (self._steps - self._steps_at_change) * self.time_step

    @property
    def steps(self) -> int:
        """Number of physics steps taken so far."""
        return self._steps

    # ------------------------------------------------------------------ loading
    def load_urdf(self, path: str, *, position=(0.0, 0.0, 0.0), orientation=(0.0, 0.0, 0.0, 1.0),
                  fixed_base: bool = True, flags: int = 0) -> int:
        """``p.loadURDF`` with C-level stdout silenced; returns the body id."""
        try:
            with quiet_stdout():
                return p.loadURDF(
                    str(path),
                    basePosition=[float(v) for v in position],
                    baseOrientation=[float(v) for v in orientation],
                    useFixedBase=bool(fixed_base),
                    flags=int(flags) | self._load_flags,
                    physicsClientId=self.client,
                )
        except p.error as exc:  # a URDF PyBullet refuses (a missing mesh, a bad element)
            raise LoadError(f"PyBullet cannot load {path}: {exc}") from None

    # ------------------------------------------------------------------ rendering
    def render_rgb(
        self,
        width: int = 320,
        height: int = 240,
        *,
        target: Sequence[float] = (0.5, 0.0, 0.5),
        distance: float = 2.0,
        yaw: float = 45.0,
        pitch: float = -25.0,
        fov: float = 60.0,
    ) -> np.ndarray:
        """Render an RGB image (``(height, width, 3)`` uint8) with ER_TINY_RENDERER.

        The camera looks at ``target`` [m] from ``distance`` [m]; ``yaw`` and ``pitch``
        are in degrees (PyBullet's ``computeViewMatrixFromYawPitchRoll`` convention).
        About 20-45 ms per 320x240 frame on this machine.
        """
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[float(v) for v in target], distance=float(distance),
            yaw=float(yaw), pitch=float(pitch), roll=0.0, upAxisIndex=2,
            physicsClientId=self.client)
        proj = p.computeProjectionMatrixFOV(
            fov=float(fov), aspect=float(width) / float(height), nearVal=0.02, farVal=20.0,
            physicsClientId=self.client)
        _, _, rgba, _, _ = p.getCameraImage(
            int(width), int(height), view, proj, renderer=p.ER_TINY_RENDERER,
            physicsClientId=self.client)
        img = np.asarray(rgba, dtype=np.uint8).reshape(int(height), int(width), 4)
        return np.ascontiguousarray(img[:, :, :3])

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Disconnect from the physics server (idempotent)."""
        if not self._closed:
            try:
                p.disconnect(physicsClientId=self.client)
            finally:
                self._closed = True

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            if not self._closed and p.isConnected(physicsClientId=self.client):
                p.disconnect(physicsClientId=self.client)
        except Exception:
            pass
