"""Speed of one headless trial, as a campaign's worker runs it, against a fresh process.

    .venv/bin/python benchmarks/trial_speed.py --json [--robots panda pr2 tiago talos] [--task open_drawer] [--repeats 3]

Per robot: a trial of ``TASK`` (seed 0, near, no video, no plot) run in this process the
way ``robohow bench``'s workers run it (``planner.campaign.run_job``: the knowledge base
loaded once, the trial planned, dry-run, simulated and its files made), ``--repeats``
times after one warm-up; reported are its wall time and real-time factor (simulated /
wall seconds, p50 over the repeats) and where the time goes (planning and the dry run;
the simulation's build and loop; the summary and files).  The peer, in the same run: the
same trial as ``robohow run ... --quiet`` in a process of its own (what each trial paid
before campaigns had workers: imports, the knowledge base from its cache, plotting).

Target (issue #10): a headless drawer trial at ≥ 10x real time.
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
sys.path.insert(0, str(ROOT))


def timed_trial(task: str, obj: str, robot: str) -> dict:
    """One warm in-process trial, split into its phases."""
    from planner.campaign import Cell, Job, trial_record, worker_reasoner
    from planner.plan import kb_plan
    from planner.trial import TrialOptions, check_geometry, simulate_trial, write_outputs

    reasoner = worker_reasoner(None)
    job = Job(Cell(task, obj, robot, "near"), 0, plot=False)
    t0 = time.perf_counter()
    f = reasoner.feasibility(task, robot=robot, obj=obj, placement="near")
    plan = kb_plan(reasoner, task, obj=obj, robot=robot, placement="near", part=None, feasibility=f)
    t1 = time.perf_counter()
    trial = check_geometry(plan, robot=robot, seed=0, placement="near", options=TrialOptions())
    t2 = time.perf_counter()
    simulate_trial(trial, TrialOptions(), progress=lambda m: None)
    t3 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        write_outputs(Path(tmp), trial, plot=False)
        trial_record(job, trial)
    t4 = time.perf_counter()
    sim = trial.summary["sim_time_s"]
    loop = trial.summary["wall_time_s"]
    return {"sim_time_s": sim, "wall_s": t4 - t0, "real_time_factor": sim / (t4 - t0),
            "phases_s": {"plan": t1 - t0, "dry_run": t2 - t1, "simulation_build": (t3 - t2) - loop,
                         "simulation_loop": loop, "summary_and_files": t4 - t3},
            "success": trial.success}


def fresh_process(task: str, obj: str, robot: str) -> dict:
    exe = Path(sys.executable).with_name("robohow")
    cmd = ([str(exe)] if exe.exists() else [sys.executable, "-m", "planner.cli"])
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        p = subprocess.run(cmd + ["run", task, "--object", obj, "--robot", robot, "--seed", "0", "--quiet",
                                  "--out", str(Path(tmp) / "run")], capture_output=True, text=True, cwd=ROOT)
        wall = time.perf_counter() - t0
        summary = json.loads((Path(tmp) / "run" / "summary.json").read_text()) if p.returncode in (0, 1) else {}
    sim = summary.get("sim_time_s")
    return {"wall_s": wall, "sim_time_s": sim, "real_time_factor": sim / wall if sim else None,
            "exit": p.returncode}


def _r(x, d=3):
    return None if x is None else round(x, d)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=["panda", "pr2", "tiago", "talos"])
    ap.add_argument("--task", default="open_drawer")
    ap.add_argument("--object", default="chest_of_drawers")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    report = {"benchmark": "trial_speed", "task": args.task, "object": args.object,
              "load_average_1min_at_start": round(os.getloadavg()[0], 2), "cpus": os.cpu_count(), "robots": {}}
    for robot in args.robots:
        timed_trial(args.task, args.object, robot)  # warm-up: first-use costs (URDF copies, caches)
        runs = [timed_trial(args.task, args.object, robot) for _ in range(max(1, args.repeats))]
        peer = fresh_process(args.task, args.object, robot)
        med = lambda key: statistics.median(r[key] for r in runs)  # noqa: E731
        phases = {k: _r(statistics.median(r["phases_s"][k] for r in runs)) for k in runs[0]["phases_s"]}
        report["robots"][robot] = {
            "worker_trial": {"wall_s_p50": _r(med("wall_s")), "sim_time_s": _r(runs[0]["sim_time_s"]),
                             "real_time_factor_p50": _r(med("real_time_factor"), 2), "phases_s_p50": phases,
                             "success": all(r["success"] for r in runs)},
            "peer_fresh_process": {k: _r(v, 2) for k, v in peer.items()},
            "target_real_time_factor": 10.0,
        }
        if not args.json:
            w = report["robots"][robot]["worker_trial"]
            print(f"{robot}: {w['real_time_factor_p50']}x real time in a worker ({w['wall_s_p50']} s), "
                  f"{report['robots'][robot]['peer_fresh_process']['real_time_factor']}x as a fresh process")
    if args.json:
        print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
