"""The benchmark scripts run and say what they measured (their numbers are the README's,
measured on a quiet machine, not asserted here: no timed assertions in tests)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _run(script: str, *args: str) -> dict:
    p = subprocess.run([sys.executable, str(REPO / "benchmarks" / script), "--json", *args], capture_output=True,
                       text=True, timeout=600, cwd=REPO)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout)


def test_the_controller_step_benchmark_runs_every_case():
    report = _run("controller_step.py", "--samples", "5", "--repeats", "1")
    assert set(report["targets"]) >= {"pose_ratio_p50", "drawer_s1_p50_us", "talos_s1_p50_us",
                                      "tiago_navigate_p50_us", "tiago_approach_p50_us"}
    assert all(t["measured"] > 0 for t in report["targets"].values())


def test_the_trial_speed_benchmark_measures_a_worker_trial_and_its_peer():
    report = _run("trial_speed.py", "--robots", "panda", "--repeats", "1")
    panda = report["robots"]["panda"]
    assert panda["worker_trial"]["success"] and panda["worker_trial"]["real_time_factor_p50"] > 0
    assert panda["peer_fresh_process"]["exit"] == 0
    phases = panda["worker_trial"]["phases_s_p50"]
    assert set(phases) == {"plan", "dry_run", "simulation_build", "simulation_loop", "summary_and_files"}
