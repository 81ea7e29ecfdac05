"""Dough scenario over robots and seeds: success, rolls, circularity, force tracking, volume.

    .venv/bin/python benchmarks/dough_runs.py --robots panda --seeds 0-9 --json [--out DIR]
    .venv/bin/python benchmarks/dough_runs.py --collect DIR --json

Each trial is ``robohow run roll_dough --robot R --seed S`` headless, in a process of its
own (a hang or crash is recorded, the others go on), its outputs under ``--out`` (default:
a temporary directory) as ``<robot>_s<seed>/``; ``--collect DIR`` reads such directories
instead of running.

Reported per robot: the success rate by the world's verdict (circularity, thickness band,
volume), the failures' last state and event; the rolls needed (rounds of the program,
p50 / max over the successes); the final circularity by the model (p50 / min); the press
force's tracking error while rolling on the dough (RMS [N] and over the set-point, p50 /
max: ``planner.dough_report``, recomputed from each run's trace); the volume drift (max);
the camera's largest axis error against the model's outline (p50 / max [mm]); the
simulated and wall time (p50) and the control step (p50 / p95 [µs], median over trials).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def seeds_of(text: str) -> list[int]:
    """``0-9`` or ``1,3,5`` or ``4``."""
    out: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.partition("-")
        out.extend(range(int(lo), int(hi) + 1) if sep else [int(lo)])
    return out


def run_trial(robot: str, seed: int, out: Path, timeout_s: float) -> None:
    cmd = [sys.executable, "-m", "planner.cli", "run", "roll_dough", "--robot", robot, "--seed", str(seed),
           "--out", str(out), "--overwrite", "--quiet"]
    try:
        subprocess.run(cmd, cwd=ROOT, timeout=timeout_s, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        out.mkdir(parents=True, exist_ok=True)
        (out / "timeout.txt").write_text(f"killed after {timeout_s:.0f} s of wall time\n")


def _tracking(run_dir: Path) -> dict:
    """The press force's tracking error, from the run's own trace and program."""
    from controller.language import program_from_data
    from planner.dough_report import force_tracking

    with open(run_dir / "trace.csv", newline="") as f:
        rows = list(csv.reader(f))
    program = program_from_data(json.loads((run_dir / "program.json").read_text()))
    return force_tracking(program, rows[0], rows[1:])


def trial_record(run_dir: Path) -> dict:
    robot, _, seed = run_dir.name.rpartition("_s")
    rec = {"robot": robot, "seed": int(seed) if seed.isdigit() else seed, "dir": str(run_dir)}
    summary_path = run_dir / "summary.json"
    if not summary_path.is_file():
        rec.update(success=False, failure="no summary.json" + (" (timed out)" if (run_dir / "timeout.txt").exists() else ""))
        return rec
    s = json.loads(summary_path.read_text())
    dough = s.get("sensing", {}).get("simulation", {}).get("dough", {})
    vision = s.get("sensing", {}).get("dough_vision", {})
    tracking = _tracking(run_dir).get("press_down", {}) if (run_dir / "trace.csv").is_file() else {}
    rolls = s.get("rolls") or []
    rec.update(success=bool(s["success"]), robot_success=bool(s["robot_success"]),
               # the rounds: looks after rolling (a run made before summary.json had "rolls": its "seen" events)
               rolls=(sum(1 for r in rolls if r.get("measured")) or len(rolls)) if rolls
               else sum(1 for t in s["transitions"] if t["event"] == "seen") or None,
               final_circularity=dough.get("final", {}).get("circularity"),
               final_thickness_mm=round(1e3 * dough["final"]["mean_thickness_m"], 2) if dough.get("final") else None,
               volume_drift=dough.get("volume_drift"), model_error=dough.get("model_error"),
               force_rms_n=tracking.get("rms_error_n"), force_rms_fraction=tracking.get("rms_error_fraction"),
               axis_error_max_mm=round(1e3 * vision["axis_error_max_m"], 2) if vision.get("axis_error_max_m") else None,
               vision_ms_p50=vision.get("ms_per_image_p50"),
               sim_time_s=s["sim_time_s"], wall_time_s=s["wall_time_s"], control_step_us=s.get("controller_step_us", {}))
    if not s["success"]:
        last = s["transitions"][-1] if s["transitions"] else {}
        rec["failure"] = f"{last.get('from')} on {last.get('event')}"
    return rec


def _p50(xs):
    xs = [x for x in xs if x is not None]
    return round(statistics.median(xs), 4) if xs else None


def aggregate(records: list[dict]) -> dict:
    out: dict = {}
    for robot in sorted({r["robot"] for r in records}):
        rs = [r for r in records if r["robot"] == robot]
        ok = [r for r in rs if r["success"]]
        out[robot] = {
            "trials": len(rs), "successes": len(ok),
            "failures": {f"seed {r['seed']}": r.get("failure") for r in rs if not r["success"]},
            "rolls": {"p50": _p50([r.get("rolls") for r in ok]), "max": max((r["rolls"] for r in ok if r.get("rolls")), default=None)},
            "final_circularity": {"p50": _p50([r.get("final_circularity") for r in ok]),
                                  "min": min((r["final_circularity"] for r in ok if r.get("final_circularity")), default=None)},
            "final_thickness_mm_p50": _p50([r.get("final_thickness_mm") for r in ok]),
            "force_rms_fraction": {"p50": _p50([r.get("force_rms_fraction") for r in rs]),
                                   "max": max((r["force_rms_fraction"] for r in rs if r.get("force_rms_fraction")), default=None)},
            "force_rms_n_p50": _p50([r.get("force_rms_n") for r in rs]),
            "volume_drift_max": max((r["volume_drift"] for r in rs if r.get("volume_drift") is not None), default=None),
            "axis_error_mm": {"p50": _p50([r.get("axis_error_max_mm") for r in rs]),
                              "max": max((r["axis_error_max_mm"] for r in rs if r.get("axis_error_max_mm")), default=None)},
            "vision_ms_p50": _p50([r.get("vision_ms_p50") for r in rs]),
            "sim_time_s_p50": _p50([r.get("sim_time_s") for r in rs]),
            "wall_time_s_p50": _p50([r.get("wall_time_s") for r in rs]),
            "control_step_us": {"p50": _p50([r.get("control_step_us", {}).get("p50") for r in rs]),
                                "p95": _p50([r.get("control_step_us", {}).get("p95") for r in rs])},
        }
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=["panda"])
    ap.add_argument("--seeds", default="0-9", help="e.g. 0-9 or 1,3,5 (default 0-9)")
    ap.add_argument("--out", help="keep the runs here (default: a temporary directory)")
    ap.add_argument("--collect", metavar="DIR", help="aggregate the <robot>_s<seed> runs in DIR; run nothing")
    ap.add_argument("--timeout", type=float, default=1200.0, help="wall seconds per trial (default 1200)")
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    args = ap.parse_args(argv)
    try:
        seeds = seeds_of(args.seeds)
    except ValueError:
        print(f"dough_runs: --seeds {args.seeds!r}: expected e.g. 0-9 or 1,3,5", file=sys.stderr)
        return 2
    report = {"benchmark": "dough_runs", "load_average_1min_at_start": round(os.getloadavg()[0], 2),
              "cpus": os.cpu_count()}
    if args.collect:
        root = Path(args.collect)
        if not root.is_dir():
            print(f"dough_runs: --collect {root}: not a directory", file=sys.stderr)
            return 2
        dirs = sorted((d for d in root.iterdir() if d.is_dir() and "_s" in d.name), key=lambda d: d.name)
    else:
        root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="dough_runs-"))
        dirs = []
        for robot in args.robots:
            for seed in seeds:
                d = root / f"{robot}_s{seed}"
                t0 = time.perf_counter()
                run_trial(robot, seed, d, args.timeout)
                dirs.append(d)
                print(f"dough_runs: {d.name} in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    records = [trial_record(d) for d in dirs]
    report["robots"] = aggregate(records)
    report["trials"] = records
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        for robot, e in report["robots"].items():
            print(f"{robot}: {e['successes']}/{e['trials']} succeeded; rolls p50 {e['rolls']['p50']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
