"""Dough model benchmark: the cost of one roll of the plastic height field (sim/dough.py).

    .venv/bin/python benchmarks/dough.py --json [--trials 5]

Each trial starts from the 2:1 elliptical dough (0.20 x 0.10 m, 20 mm thick, 2 mm cells on
a 0.5 m grid), its major axis at a random yaw, and rolls it five times along its current
minor axis (known here from the start shape: the first roll across the major axis, then
alternating), the pin 12, 11, 10, 9, 8 mm above the table.  Reported: the time per roll
(p50 / p95 / max [ms], both strokes), the pin steps per roll, the volume drift over all the
rolls (relative), and the target (roll <= 20 ms, issue #9).  The height-field update in
PyBullet and the vision are not in this model and are not timed here.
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
    for _ in range(args.trials):
        yaw = float(rng.uniform(-math.pi, math.pi))
        dough = DoughModel.ellipse(0.20, 0.10, 0.02, yaw=yaw)
        v0 = dough.volume
        for k, z in enumerate(PIN_HEIGHTS):
            theta = yaw + (math.pi / 2 if k % 2 == 0 else 0.0)  # along the minor axis
            t0 = time.perf_counter()
            result = dough.roll((0.0, 0.0), theta, z)
            times.append(time.perf_counter() - t0)
            steps.append(result.steps)
        drifts.append(abs(dough.volume - v0) / v0)
    ms = np.asarray(times) * 1e3
    p50 = round(float(np.percentile(ms, 50)), 2)
    report = {"benchmark": "dough", "trials": args.trials, "rolls": len(times), "cpus": os.cpu_count(),
              "load_average_1min_at_start": round(os.getloadavg()[0], 2),
              "roll_ms": {"p50": p50, "p95": round(float(np.percentile(ms, 95)), 2), "max": round(float(ms.max()), 2)},
              "steps_per_roll_p50": int(np.median(steps)),
              "volume_drift_max": float(max(drifts)),
              "targets": {"roll_ms_p50": {"target": f"<= {TARGET_ROLL_MS:g}", "measured": p50,
                                          "met": p50 <= TARGET_ROLL_MS}}}
    return finish(report, t_start, as_json=args.json)


if __name__ == "__main__":
    sys.exit(main())
