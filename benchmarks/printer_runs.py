"""Printer scenario over robots and seeds: success, localisation, time per phase, control step.

    .venv/bin/python benchmarks/printer_runs.py --robots pr2 tiago --seeds 0-9 --json [--out DIR]
    .venv/bin/python benchmarks/printer_runs.py --collect DIR --json

Each trial is ``robohow run operate_printer --robot R --seed S`` headless (no video), in a
process of its own (a hang or crash of one trial is recorded, the others go on), its outputs
under ``--out`` (default: a temporary directory) as ``<robot>_s<seed>/``.  ``--collect DIR``
reads the ``summary.json`` of every such directory instead of running (the README's table
was made from a sweep's directories this way).

Reported per robot: the success rate by the world's verdict (tray, cover, power), with the
failures' last state and event; the localisation errors at the first and the final
estimate (position [mm], angle [deg]: p50 and max); the simulated time per phase (search,
navigate, look, tray, let go, cover, button: p50 [s], from the transitions and the program's
state names); the whole run's simulated and wall time (p50); and the control step (the
runs' own p50 and p95 [µs] of ``TaskController.step``, their median over the trials):
the control step of each robot in this scenario; and the recognition time per image over every
image of the robot's runs (p50, p95, mean [ms]) with how many were decided by the look at
the prior estimate (tracking).  The load average at the start is in the
report (the machine is shared).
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

ROOT = Path(__file__).resolve().parents[1]
PHASES = ("search", "navigate", "look", "open_lower_tray", "let_go", "open_upper_cover", "push_power_button")


def seeds_of(text: str) -> list[int]:
    """``0-9`` or ``1,3,5`` or ``4``."""
    out: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.partition("-")
        out.extend(range(int(lo), int(hi) + 1) if sep else [int(lo)])
    return out


def run_trial(robot: str, seed: int, out: Path, timeout_s: float) -> None:
    """One run in its own process; its summary.json is what counts."""
    cmd = [sys.executable, "-m", "planner.cli", "run", "operate_printer", "--robot", robot, "--seed", str(seed),
           "--out", str(out), "--overwrite", "--quiet"]
    try:
        subprocess.run(cmd, cwd=ROOT, timeout=timeout_s, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        out.mkdir(parents=True, exist_ok=True)
        (out / "timeout.txt").write_text(f"killed after {timeout_s:.0f} s of wall time\n")


def phase_times(summary: dict, program: dict) -> dict[str, float]:
    """Simulated seconds per phase: a state's time runs from its entry to the next transition;
    a state belongs to the phase whose name its task starts with (``program``: the run's
    program.json)."""
    tasks = {name: state["task"] for name, state in program["states"].items()}
    out: dict[str, float] = {}
    t_prev, state = 0.0, program["initial"]
    for tr in summary["transitions"]:
        phase = next((p for p in PHASES if tasks.get(state, "").startswith(p)), tasks.get(state, state))
        out[phase] = out.get(phase, 0.0) + tr["t"] - t_prev
        t_prev, state = tr["t"], tr["to"]
    return out


def trial_record(run_dir: Path) -> dict:
    rec = {"run": run_dir.name}
    summary_file = run_dir / "summary.json"
    if not summary_file.is_file():
        rec["outcome"] = "timeout" if (run_dir / "timeout.txt").is_file() else "no summary (crashed)"
        return rec
    s = json.loads(summary_file.read_text())
    program = json.loads((run_dir / "program.json").read_text())
    rec.update(robot=s["robot"], seed=s["seed"], success=bool(s["world"]["met"]), final_state=s["final_state"],
               sim_time_s=s["sim_time_s"], wall_time_s=s["wall_time_s"],
               step_us=s.get("controller_step_us", {}), phases=phase_times(s, program))
    if s["transitions"]:
        last = s["transitions"][-1]
        rec["last"] = f"{last['from']} ({program['states'].get(last['from'], {}).get('task', '?')}) on {last['event']}"
    vision = (s.get("sensing") or {}).get("vision") or {}
    for key in ("first_estimate", "final_estimate"):
        est = vision.get(key)
        if est and est.get("position_error_m") is not None:
            # the estimate the robot acted on (fused over the views), where the run has it
            fused = est.get("estimate_error_m") is not None
            rec[key] = {"distance_m": est["distance_m"],
                        "position_mm": 1000 * est["estimate_error_m" if fused else "position_error_m"],
                        "angle_deg": est["estimate_angle_error_deg" if fused else "angle_error_deg"]}
    rec["recognition_s"] = [r["seconds"] for r in vision.get("log", [])]
    rec["prior_looks"] = sum(r.get("stage") == "prior look" for r in vision.get("log", []))
    rec["outcome"] = "success" if rec["success"] else "failure"
    return rec


def _p50(xs):
    xs = [x for x in xs if x is not None]
    return round(statistics.median(xs), 3) if xs else None


def aggregate(records: list[dict]) -> dict:
    by_robot: dict[str, list[dict]] = {}
    for r in records:
        by_robot.setdefault(r.get("robot", r["run"].rsplit("_s", 1)[0]), []).append(r)
    out = {}
    for robot, recs in sorted(by_robot.items()):
        done = [r for r in recs if "success" in r]
        wins = [r for r in done if r["success"]]
        entry = {"trials": len(recs), "successes": len(wins),
                 "failures": {r["run"]: r.get("last", r["outcome"]) for r in recs if not r.get("success")}}
        for key in ("first_estimate", "final_estimate"):
            ests = [r[key] for r in done if key in r]
            if ests:
                entry[key] = {"distance_m_p50": _p50([e["distance_m"] for e in ests]),
                              "position_mm_p50": _p50([e["position_mm"] for e in ests]),
                              "position_mm_max": round(max(e["position_mm"] for e in ests), 2),
                              "angle_deg_p50": _p50([e["angle_deg"] for e in ests]),
                              "angle_deg_max": round(max(e["angle_deg"] for e in ests), 3)}
        entry["phase_s_p50"] = {p: _p50([r["phases"].get(p) for r in wins]) for p in PHASES}
        entry["sim_time_s_p50"] = _p50([r["sim_time_s"] for r in wins])
        entry["wall_time_s_p50"] = _p50([r["wall_time_s"] for r in done])
        entry["control_step_us"] = {"p50": _p50([r["step_us"].get("p50") for r in done]),
                                    "p95": _p50([r["step_us"].get("p95") for r in done])}
        per_image = sorted(1e3 * x for r in done for x in r.get("recognition_s", []))
        if per_image:  # every image of every run, pooled
            entry["recognition_ms"] = {"p50": round(statistics.median(per_image), 1),
                                       "p95": round(per_image[min(len(per_image) - 1, int(0.95 * len(per_image)))], 1),
                                       "mean": round(statistics.fmean(per_image), 1), "images": len(per_image),
                                       "accepted_prior_looks": sum(r.get("prior_looks", 0) for r in done)}
        out[robot] = entry
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=["pr2"])
    ap.add_argument("--seeds", default="0-9", help="e.g. 0-9 or 1,3,5 (default 0-9)")
    ap.add_argument("--out", help="keep the runs here (default: a temporary directory)")
    ap.add_argument("--collect", metavar="DIR", help="aggregate the <robot>_s<seed> runs in DIR; run nothing")
    ap.add_argument("--timeout", type=float, default=1200.0, help="wall seconds per trial (default 1200)")
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    args = ap.parse_args(argv)
    try:
        seeds = seeds_of(args.seeds)
    except ValueError:
        print(f"printer_runs: --seeds {args.seeds!r}: expected e.g. 0-9 or 1,3,5", file=sys.stderr)
        return 2
    report = {"benchmark": "printer_runs", "load_average_1min_at_start": round(os.getloadavg()[0], 2),
              "cpus": os.cpu_count()}
    if args.collect:
        root = Path(args.collect)
        if not root.is_dir():
            print(f"printer_runs: --collect {root}: not a directory", file=sys.stderr)
            return 2
        dirs = sorted(d for d in root.iterdir() if d.is_dir() and "_s" in d.name)
    else:
        root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="printer_runs-"))
        dirs = []
        for robot in args.robots:
            for seed in seeds:
                d = root / f"{robot}_s{seed}"
                t0 = time.perf_counter()
                run_trial(robot, seed, d, args.timeout)
                dirs.append(d)
                print(f"printer_runs: {d.name} in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    records = [trial_record(d) for d in dirs]
    report["robots"] = aggregate(records)
    report["trials"] = records
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        for robot, e in report["robots"].items():
            print(f"{robot}: {e['successes']}/{e['trials']} succeeded; control step p50 {e['control_step_us']['p50']} µs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
