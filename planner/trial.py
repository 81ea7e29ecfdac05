"""One trial: a plan run in the simulation, what it came to, and the files it leaves.

``robohow run`` (``planner.cli``) and a campaign's workers (``planner.campaign``) run their
trials here, so that a trial means the same in both:

1. the kinematic dry run of the plan in the trial's scene, where the scene has one
   (``planner.dry_run``): a geometry that does not allow the program ends the trial
   before the physics (:attr:`Trial.refused`);
2. the simulation (``planner.runner.simulate``);
3. the verdicts: the robot's (its program ended in a success state) and the world's (the
   task's goal measured in the simulated world, ``planner.plan.WorldGoal``); a trial
   succeeds when both say so and it was not interrupted;
4. the summary (``summary.json``), with what the reports of its object's kind add
   (``planner.reports``).

:func:`write_outputs` writes ``summary.json``, ``program.json``, ``trace.csv`` and, when
asked, ``expressions.png`` and ``run.gif``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

from planner.plan import RunPlan, dry_run_of, no_dry_run
from planner.runner import RunConfig, RunResult, simulate

__all__ = ["TrialOptions", "Trial", "run_plan", "check_geometry", "simulate_trial", "write_outputs", "sensed_line"]


@dataclass(frozen=True)
class TrialOptions:
    """How a trial runs (the same for every trial of a campaign)."""

    solver: str = "daqp"
    max_sim_time: Optional[float] = None  # [s]; default: the program's own budget (runner.budget_of)
    video: bool = False
    gui: bool = False
    hide_object: bool = False
    check_geometry: bool = True  # the kinematic dry run before the physics, where the scene has one


@dataclass
class Trial:
    """What one trial came to."""

    plan: RunPlan
    robot: str
    seed: int
    placement: str
    dry: object = None  # planner.dry_run.DryRun, or None when there was none
    dry_skipped: str = ""  # why the scene has no dry run ('' when it has one)
    result: Optional[RunResult] = None  # None when the dry run refused the trial
    summary: Optional[dict] = None

    @property
    def refused(self) -> bool:
        """The dry run found that the scene's geometry does not allow the program."""
        return self.dry is not None and not self.dry.ok

    @property
    def success(self) -> bool:
        return bool(self.summary and self.summary["success"])


def run_plan(plan: RunPlan, *, robot: str, seed: int, placement: str, options: TrialOptions = TrialOptions(),
             progress: Optional[Callable[[str], None]] = None) -> Trial:
    """One trial of ``plan``: :func:`check_geometry`, then :func:`simulate_trial` unless
    the dry run refused it."""
    trial = check_geometry(plan, robot=robot, seed=seed, placement=placement, options=options)
    if not trial.refused:
        simulate_trial(trial, options, progress=progress)
    return trial


def check_geometry(plan: RunPlan, *, robot: str, seed: int, placement: str,
                   options: TrialOptions = TrialOptions()) -> Trial:
    """The trial with its kinematic dry run done, where its scene has one and
    ``options.check_geometry`` asks for it (RunError where the run would fail to start)."""
    trial = Trial(plan, robot, seed, placement, dry_skipped=no_dry_run(plan, placement))
    if not trial.dry_skipped and options.check_geometry:
        trial.dry = dry_run_of(plan, seed=seed, placement=placement, solver=options.solver)
    return trial


def simulate_trial(trial: Trial, options: TrialOptions = TrialOptions(),
                   progress: Optional[Callable[[str], None]] = None) -> Trial:
    """Run the trial in the simulation and summarise it (RunError for a scene that cannot
    be built); ``progress`` gets the run's progress lines (None: standard error)."""
    plan = trial.plan
    cfg = RunConfig(robot=trial.robot, object=plan.object, seed=trial.seed, placement=trial.placement,
                    gui=options.gui, video=options.video, solver=options.solver,
                    max_sim_time=options.max_sim_time, hide_object=options.hide_object)
    trial.result = simulate(plan.program, plan.platform, plan.models, cfg, kinds=plan.kinds,
                            anchor_role=plan.anchor_role, part=plan.part, room=plan.room, sources=plan.sources,
                            progress=progress)
    trial.summary = _summary(trial, options)
    return trial


def _summary(trial: Trial, options: TrialOptions) -> dict:
    from planner.reports import run_reports

    plan, result = trial.plan, trial.result
    world = plan.goal.to_json(result.scene_values) if plan.goal is not None else None
    success = result.success and (world is None or bool(world["met"])) and not result.interrupted
    help_request = None
    if not result.success and not result.interrupted and result.transitions:
        failed = plan.program.states.get(result.transitions[-1]["from"])
        if failed is not None and failed.help:
            seen = ((name, sensed_line(s)) for name, s in result.sensing.items())
            help_request = failed.help + "".join(f"; {name}: {line}" for name, line in seen if line)
    summary = {
        "success": success,
        "robot_success": result.success,
        "world": world,
        "notes": plan.notes,
        "interrupted": result.interrupted,
        "task": plan.task,
        "object": plan.object,
        "robot": trial.robot,
        "seed": trial.seed,
        "placement": trial.placement,
        "program": plan.program_source,
        "program_name": plan.program.name,
        "feasibility": plan.feasibility,
        "dry_run": trial.dry.to_json() if trial.dry is not None else None,
        "final_state": result.final_state,
        "sim_time_s": result.sim_time_s,
        "sim_time_budget_s": result.budget_s,
        "wall_time_s": result.wall_time_s,
        "transitions": result.transitions,
        "scene": result.scene,
        "q_final": result.q_final,
        "scene_values": result.scene_values,
        "solver": options.solver,
        "controller_step_us": result.step_time_us,
        "largest_slacks": result.largest_slacks,
        "faults": result.faults[:20],
        "fault_count": len(result.faults),
        "control_steps": result.control_steps,
        "steps_with_lower_level_dropped": result.truncated_steps,
        "help_request": help_request,
    }
    summary.update(run_reports(plan.kinds, plan.program, result))  # e.g. a dough's rolls
    if result.sensing:
        summary["sensing"] = result.sensing
    return summary


def write_outputs(out: Path, trial: Trial, *, plot: bool = True) -> list[str]:
    """Write the trial's files into ``out`` (which exists); the names written, in order."""
    from planner import outputs

    plan, result = trial.plan, trial.result
    outputs.write_summary(out / "summary.json", trial.summary)
    (out / "program.json").write_text(json.dumps(plan.program_data, indent=2) + "\n")  # the program as run
    outputs.write_trace(out / "trace.csv", result.trace_header, result.trace)
    files = ["summary.json", "program.json", "trace.csv"]
    if plot:
        outputs.plot_expressions(out / "expressions.png", plan.program, result.trace_header, result.trace,
                                 result.transitions,
                                 f"{plan.program.name} on {trial.robot}, {plan.object} seed {trial.seed}")
        files.append("expressions.png")
    if result.frames:
        outputs.write_gif(out / "run.gif", result.frames)
        files.append("run.gif")
    return files


def sensed_line(summary: dict) -> str:
    """What a perception source saw, in a line (for a request for help); '' for a record
    that is no camera's (the simulation's objects)."""
    if "images" not in summary:
        return ""
    if "measured" in summary:  # an outline measured (the dough's camera)
        last = summary.get("last_circularity")
        return (f"{summary['images']} images, {summary['measured']} measured the outline"
                + (f" (circularity {last:.3f} at the last)" if last is not None else ""))
    parts = [f"{summary.get('images', 0)} images", f"{summary.get('detections', 0)} detections"]
    if summary.get("false_detections"):
        parts.append(f"{summary['false_detections']} rejected as implausible")
    return ", ".join(parts)
