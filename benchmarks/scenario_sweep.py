"""What the scenario sweeps share (``printer_runs.py``, ``dough_runs.py``): the seed ranges,
one trial in a process of its own, and the command line that runs or collects the trials.

A trial is ``robohow run TASK --robot R --seed S`` headless, its outputs in
``<out>/<robot>_s<seed>/``; a hang is recorded (``timeout.txt``) and the sweep goes on.
``--collect DIR`` reads such directories instead of running.  Each script gives how a
trial's directory becomes a record, how records become the per-robot report, and the line
printed without ``--json``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]


sys.path.insert(0, str(ROOT))
from planner.campaign import MAX_SEEDS, parse_seeds  # noqa: E402  (the project's root)


def seeds_of(text: str) -> list[int]:
    """``0-9`` or ``1,3,5`` or ``4`` (``planner.campaign.parse_seeds``); ValueError for
    anything else, a range that runs backwards, or more than :data:`MAX_SEEDS` seeds."""
    return parse_seeds(text)


def median(xs, digits: int):
    """The median of the values that are not None, rounded; None when there are none."""
    xs = [x for x in xs if x is not None]
    return round(statistics.median(xs), digits) if xs else None


def run_trial(task: str, robot: str, seed: int, out: Path, timeout_s: float) -> None:
    """One run in its own process; its summary.json is what counts."""
    cmd = [sys.executable, "-m", "planner.cli", "run", task, "--robot", robot, "--seed", str(seed),
           "--out", str(out), "--overwrite", "--quiet"]
    try:
        subprocess.run(cmd, cwd=ROOT, timeout=timeout_s, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        out.mkdir(parents=True, exist_ok=True)
        (out / "timeout.txt").write_text(f"killed after {timeout_s:.0f} s of wall time\n")


def sweep_main(argv, *, name: str, task: str, doc: str, default_robots: list[str],
               trial_record: Callable[[Path], dict], aggregate: Callable[[list], dict],
               line: Callable[[str, dict], str]) -> int:
    """The command line of a sweep ``name`` over ``task`` (module docstring)."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=default_robots)
    ap.add_argument("--seeds", default="0-9", help="e.g. 0-9 or 1,3,5 (default 0-9)")
    ap.add_argument("--out", help="keep the runs here (default: a temporary directory)")
    ap.add_argument("--collect", metavar="DIR", help="aggregate the <robot>_s<seed> runs in DIR; run nothing")
    ap.add_argument("--timeout", type=float, default=1200.0, help="wall seconds per trial (default 1200)")
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    args = ap.parse_args(argv)
    try:
        seeds = seeds_of(args.seeds)
    except ValueError:
        print(f"{name}: --seeds {args.seeds!r}: expected e.g. 0-9 or 1,3,5 (ranges upwards, at most "
              f"{MAX_SEEDS} seeds)", file=sys.stderr)
        return 2
    if not args.timeout > 0:
        print(f"{name}: --timeout {args.timeout:g}: must be positive (wall seconds per trial)", file=sys.stderr)
        return 2
    report = {"benchmark": name, "load_average_1min_at_start": round(os.getloadavg()[0], 2),
              "cpus": os.cpu_count()}
    if args.collect:
        root = Path(args.collect)
        if not root.is_dir():
            print(f"{name}: --collect {root}: not a directory", file=sys.stderr)
            return 2
        dirs = sorted(d for d in root.iterdir() if d.is_dir() and "_s" in d.name)
    else:
        root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix=f"{name}-"))
        dirs = []
        for robot in args.robots:
            for seed in seeds:
                d = root / f"{robot}_s{seed}"
                t0 = time.perf_counter()
                run_trial(task, robot, seed, d, args.timeout)
                dirs.append(d)
                print(f"{name}: {d.name} in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    records = [trial_record(d) for d in dirs]
    report["robots"] = aggregate(records)
    report["trials"] = records
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        for robot, e in report["robots"].items():
            print(line(robot, e))
    return 0
