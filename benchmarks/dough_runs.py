"""Dough scenario over robots and seeds: success, rolls, circularity, force tracking, volume.

    .venv/bin/python benchmarks/dough_runs.py --robots panda --seeds 0-9 --json [--out DIR]
    .venv/bin/python benchmarks/dough_runs.py --collect DIR --json

Each trial is ``robohow run roll_dough --robot R --seed S`` headless, in a process of its
own (a hang or crash is recorded, the others go on), its outputs under ``--out`` (default:
a temporary directory) as ``<robot>_s<seed>/``; ``--collect DIR`` reads such directories
instead of running.

Reported per robot: the success rate by the world's verdict (circularity, thickness band,
volume), the failures' last state and event; the rounds needed (the program's looks, each
after rolling out and back, p50 / max over the successes) and the rolls (``summary.json``'s
records: the strokes between two clear views of the camera, which may see the dough between
the two strokes of a round); the final circularity by the model (p50 / min); the press
force's tracking error while rolling on the dough (RMS [N] and over the set-point, p50 /
max: ``planner.dough_report``, recomputed from each run's trace); the volume drift (max);
the camera's largest axis error against the model's outline (p50 / max [mm]); the
simulated and wall time (p50) and the control step (p50 / p95 [µs], median over trials).
"""
from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenario_sweep import ROOT, median, sweep_main  # noqa: E402  (benchmarks/, the script's own folder)

sys.path.insert(0, str(ROOT))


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
               # the rounds: the looks after rolling; the rolls: summary.json's records
               rounds=sum(1 for t in s["transitions"] if t["event"] == "seen") or None,
               rolls=(sum(1 for r in rolls if r.get("measured")) or len(rolls)) if rolls else None,
               final_circularity=dough.get("final", {}).get("circularity"),
               final_thickness_mm=round(1e3 * dough["final"]["mean_thickness_m"], 2) if dough.get("final") else None,
               volume_drift=dough.get("volume_drift"), model_error=dough.get("model_error"),
               force_rms_n=tracking.get("rms_error_n"), force_rms_fraction=tracking.get("rms_error_fraction"),
               # where the force is regulated: the pin not held up at its guide (planner.dough_report)
               force_rms_regulated_fraction=tracking.get("regulated", {}).get("rms_error_fraction"),
               axis_error_max_mm=round(1e3 * vision["axis_error_max_m"], 2) if vision.get("axis_error_max_m") else None,
               vision_ms_p50=vision.get("ms_per_image_p50"),
               sim_time_s=s["sim_time_s"], wall_time_s=s["wall_time_s"], control_step_us=s.get("controller_step_us", {}))
    if not s["success"]:
        last = s["transitions"][-1] if s["transitions"] else {}
        rec["failure"] = f"{last.get('from')} on {last.get('event')}"
    return rec


def _p50(xs):
    return median(xs, 4)


def aggregate(records: list[dict]) -> dict:
    out: dict = {}
    for robot in sorted({r["robot"] for r in records}):
        rs = [r for r in records if r["robot"] == robot]
        ok = [r for r in rs if r["success"]]
        out[robot] = {
            "trials": len(rs), "successes": len(ok),
            "failures": {f"seed {r['seed']}": r.get("failure") for r in rs if not r["success"]},
            "rounds": {"p50": _p50([r.get("rounds") for r in ok]), "max": max((r["rounds"] for r in ok if r.get("rounds")), default=None)},
            "rolls": {"p50": _p50([r.get("rolls") for r in ok]), "max": max((r["rolls"] for r in ok if r.get("rolls")), default=None)},
            "final_circularity": {"p50": _p50([r.get("final_circularity") for r in ok]),
                                  "min": min((r["final_circularity"] for r in ok if r.get("final_circularity")), default=None)},
            "final_thickness_mm_p50": _p50([r.get("final_thickness_mm") for r in ok]),
            "force_rms_fraction": {"p50": _p50([r.get("force_rms_fraction") for r in rs]),
                                   "max": max((r["force_rms_fraction"] for r in rs if r.get("force_rms_fraction")), default=None)},
            "force_rms_n_p50": _p50([r.get("force_rms_n") for r in rs]),
            "force_rms_regulated_fraction": {"p50": _p50([r.get("force_rms_regulated_fraction") for r in rs]),
                                             "max": max((r["force_rms_regulated_fraction"] for r in rs
                                                         if r.get("force_rms_regulated_fraction")), default=None)},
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
    return sweep_main(argv, name="dough_runs", task="roll_dough", doc=__doc__, default_robots=["panda"],
                      trial_record=trial_record, aggregate=aggregate,
                      line=lambda robot, e: f"{robot}: {e['successes']}/{e['trials']} succeeded; "
                                            f"rounds p50 {e['rounds']['p50']}, rolls p50 {e['rolls']['p50']}")


if __name__ == "__main__":
    sys.exit(main())
