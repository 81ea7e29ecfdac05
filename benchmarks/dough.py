"""Dough benchmark: the model's cost per roll, the height field's update in PyBullet, the vision per image.

    .venv/bin/python benchmarks/dough.py --json [--trials 5]

Each trial starts from the 2:1 elliptical dough (0.20 x 0.10 m, 20 mm thick, 2 mm cells on
a 0.5 m grid), its major axis at a random yaw, and rolls it five times along its current
minor axis (known here from the start shape: the first roll across the major axis, then
alternating), the pin 12, 11, 10, 9, 8 mm above the table.  Reported: the time per roll
(p50 / p95 / max [ms], both strokes), the pin steps per roll and the volume drift over all
the rolls (relative).  After each roll, in a PyBullet world with the table: the height
field's data replaced from the model, in place (what ``sim.dough_scene.DoughBody`` does when the dough has
changed, at most every 0.25 s of simulated time) [ms]; the overhead camera's image at
320 x 240 (TinyRenderer, not vision: reported apart) [ms]; and the vision on it
(``perception.dough_source.DoughVisionSource.measure``: the outline twice, the second time
on the plane at half the mean thickness) [ms] with its largest axis error against the
model's outline [mm].  Targets (issue #9): roll <= 20 ms, vision <= 5 ms at 320 x 240.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from report_output import finish  # noqa: E402  (benchmarks/, the script's own folder)

from sim.dough import DoughModel  # noqa: E402

TARGET_ROLL_MS = 20.0
TARGET_VISION_MS = 5.0
PIN_HEIGHTS = (0.012, 0.011, 0.010, 0.009, 0.008)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    ap.add_argument("--trials", type=int, default=5, help="doughs rolled (default 5)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.trials < 1:
        print("benchmarks/dough.py: --trials must be at least 1", file=sys.stderr)
        return 2
    t_start = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    times, steps, drifts = [], [], []
    updates, images, visions, errors = [], [], [], []
    for _ in range(args.trials):
        yaw = float(rng.uniform(-math.pi, math.pi))
        dough = DoughModel.ellipse(0.20, 0.10, 0.02, yaw=yaw)
        v0 = dough.volume
        shown = _Shown(dough)
        for k, z in enumerate(PIN_HEIGHTS):
            theta = yaw + (math.pi / 2 if k % 2 == 0 else 0.0)  # along the minor axis
            t0 = time.perf_counter()
            result = dough.roll((0.0, 0.0), theta, z)
            times.append(time.perf_counter() - t0)
            steps.append(result.steps)
            update, image, vision, error = shown.after_roll()
            updates.append(update)
            images.append(image)
            visions.append(vision)
            errors.append(error)
        shown.close()
        drifts.append(abs(dough.volume - v0) / v0)
    ms = np.asarray(times) * 1e3
    p50 = round(float(np.percentile(ms, 50)), 2)
    vision_p50 = round(1e3 * float(np.median(visions)), 2)
    report = {"benchmark": "dough", "trials": args.trials, "rolls": len(times), "cpus": os.cpu_count(),
              "load_average_1min_at_start": round(os.getloadavg()[0], 2),
              "roll_ms": {"p50": p50, "p95": round(float(np.percentile(ms, 95)), 2), "max": round(float(ms.max()), 2)},
              "steps_per_roll_p50": int(np.median(steps)),
              "volume_drift_max": float(max(drifts)),
              "height_field_update_ms": _stats(updates), "image_320x240_ms": _stats(images),
              "vision_320x240_ms": _stats(visions),
              "vision_axis_error_mm": {"p50": round(1e3 * float(np.median(errors)), 2),
                                       "max": round(1e3 * float(np.max(errors)), 2)},
              "targets": {"roll_ms_p50": {"target": f"<= {TARGET_ROLL_MS:g}", "measured": p50,
                                          "met": p50 <= TARGET_ROLL_MS},
                          "vision_ms_p50": {"target": f"<= {TARGET_VISION_MS:g}", "measured": vision_p50,
                                            "met": vision_p50 <= TARGET_VISION_MS}}}
    return finish(report, t_start, as_json=args.json)


def _stats(seconds) -> dict:
    ms = np.asarray(seconds) * 1e3
    return {"p50": round(float(np.percentile(ms, 50)), 2), "p95": round(float(np.percentile(ms, 95)), 2)}


class _Shown:
    """The dough on the shipped table in a PyBullet world, its overhead camera and vision."""

    def __init__(self, dough: DoughModel):
        from perception.camera import CameraIntrinsics, Pose
        from perception.dough_source import OVERHEAD_ROTATION, DoughVisionSource
        from sim.camera import render_with_bodies
        from sim.dough_scene import DoughBody, DoughSceneModel
        from sim.world import World

        self.world = World(gui=False, time_step=1.0 / 240.0)
        import pybullet as p

        cid = self.world.client
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.4, 0.6, 0.02], physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.4, 0.6, 0.02], rgbaColor=[0.22, 0.2, 0.19, 1],
                                  physicsClientId=cid)
        p.createMultiBody(0.0, col, vis, [0.0, 0.0, 0.73], physicsClientId=cid)
        model = DoughSceneModel("dough", "dough", 0.2, 0.1, 0.02, dough.params, "table")
        self.body = DoughBody(self.world, model, dough, (0.0, 0.0, 0.75))
        intrinsics = CameraIntrinsics.from_vertical_fov(320, 240, math.radians(30.0))
        pose = Pose(np.array([0.0, 0.0, 1.55]), OVERHEAD_ROTATION)
        self._render = lambda: render_with_bodies(cid, pose.position, pose.rotation, intrinsics, near=0.16, far=2.4,
                                                  shadow=False)
        self.source = DoughVisionSource("dough", intrinsics, pose, lambda: self._render(), table_height=0.75,
                                        volume=dough.volume, truth=lambda: {})

    def after_roll(self) -> tuple[float, float, float, float]:
        body = self.body
        t0 = time.perf_counter()
        body.show()  # the model changed outside the physics: the field shows it now
        t1 = time.perf_counter()
        rgb, bodies = self._render()
        t2 = time.perf_counter()
        m = self.source.measure(rgb, np.zeros(bodies.shape, bool))
        t3 = time.perf_counter()
        o = body.dough.outline()
        error = max(abs(m.major - o.major), abs(m.minor - o.minor)) if m is not None else math.inf
        return t1 - t0, t2 - t1, t3 - t2, error

    def close(self) -> None:
        self.world.close()


if __name__ == "__main__":
    sys.exit(main())
