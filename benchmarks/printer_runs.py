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

import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenario_sweep import median, sweep_main  # noqa: E402  (benchmarks/, the script's own folder)

PHASES = ("search", "navigate", "look", "open_lower_tray", "let_go", "open_upper_cover", "push_power_button")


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
    return median(xs, 3)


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
    return sweep_main(argv, name="printer_runs", task="operate_printer", doc=__doc__, default_robots=["pr2"],
                      trial_record=trial_record, aggregate=aggregate,
                      line=lambda robot, e: f"{robot}: {e['successes']}/{e['trials']} succeeded; "
                                            f"control step p50 {e['control_step_us']['p50']} µs")


if __name__ == "__main__":
    sys.exit(main())
