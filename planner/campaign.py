"""A benchmark campaign (issue #10): task × object × robot × placement × seed.

A *cell* is task × object × robot × placement; a *trial* is a cell and a seed.  The
knowledge base is asked first, once per cell (:func:`plan_cells`): a cell it refuses, or
whose robot has no simulation model, is not simulated; its reason is the cell's result.
The other cells' trials run through :mod:`planner.trial` in workers that keep their
imports and knowledge base (``planner.executors``), and each comes back as a
:class:`TrialOutput`: its record (:func:`trial_record`, small and flat: what a campaign
aggregates) and its files.  :class:`CampaignStore` keeps them on disk, one directory a
trial, the record written last and atomically, so that a killed campaign loses at most
the trials that were running and ``--resume`` runs only those without a record.

:func:`aggregate` makes the cells' statistics: the success rate by the world's verdict
with its 95 % Wilson interval, the robot's own verdict beside it (false successes: the
robot said success and the world says the goal is not reached; false failures the other
way), time p50/p95, the largest QP residuals and constraint slacks, force tracking,
localisation and what the object kind's report adds (``planner.reports``), and per task
the robot that does it best.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections import Counter
from contextlib import ExitStack, contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterable, Iterator, Optional, Sequence

from controller.documents import read_document
from ontology.extension import LOCK_NAME, directory_lock, write_atomically

__all__ = ["Cell", "Job", "CellPlan", "TrialOutput", "CampaignSpec", "CampaignError", "CampaignStore", "plan_cells",
           "trial_record", "run_job", "failed_record", "aggregate", "wilson", "parse_seeds", "MAX_SEEDS", "MAX_TRIALS",
           "OUTCOMES"]

MAX_SEEDS = 10_000  #: seeds one campaign may ask for (a range is checked before it is listed)
MAX_TRIALS = 100_000  #: trials one campaign may hold
FORMAT = "robohow-campaign-1"
#: what a trial can come to
OUTCOMES = ("success", "failure", "refused", "error", "timeout", "crashed", "interrupted")


class CampaignError(ValueError):
    """Bad input for a campaign (names, seeds, an output directory that holds something else)."""


def parse_seeds(text: str) -> list[int]:
    """``0-9`` or ``1,3,5`` or ``4``; CampaignError for anything else, a range that runs
    backwards, or more than :data:`MAX_SEEDS` seeds in all."""
    out: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        try:
            first, last = int(lo), int(hi) if sep else int(lo)
        except ValueError:
            raise CampaignError(f"seeds {text!r}: {part!r} is not a seed or a range like 0-9") from None
        if first < 0 or last < first:
            raise CampaignError(f"seeds {text!r}: {part!r} is not a range upwards of non-negative seeds")
        if len(out) + last - first + 1 > MAX_SEEDS:
            raise CampaignError(f"seeds {text!r}: more than {MAX_SEEDS} seeds")
        out.extend(range(first, last + 1))
    if len(set(out)) != len(out):
        raise CampaignError(f"seeds {text!r}: a seed is named twice")
    return out


@dataclass(frozen=True, order=True)
class Cell:
    task: str
    object: str
    robot: str
    placement: str

    @property
    def key(self) -> str:
        return f"{self.task}-{self.object}-{self.robot}-{self.placement}"


@dataclass(frozen=True)
class Job:
    """One trial to run: what a worker needs (plain data: it crosses processes)."""

    cell: Cell
    seed: int
    solver: str = "daqp"
    max_sim_time: Optional[float] = None
    video: bool = False
    plot: bool = True

    @property
    def key(self) -> str:
        return f"{self.cell.key}/s{self.seed}"


@dataclass
class CellPlan:
    """A cell and the knowledge base's word on it."""

    cell: Cell
    simulate: bool  # its trials run
    verdict: str  # "feasible", "infeasible" (the robot lacks something), "not applicable" (the object does), "not simulated"
    reasons: list[str] = field(default_factory=list)  # why not, one line each
    remedies: list[str] = field(default_factory=list)


@dataclass
class TrialOutput:
    """What a worker sends back: the record and the trial's files (name -> bytes)."""

    record: dict
    files: dict = field(default_factory=dict)


@dataclass(frozen=True)
class CampaignSpec:
    """The grid and how its trials run; stored with the campaign (``spec.json``) so that
    ``--resume`` continues the same one."""

    tasks: tuple
    robots: tuple
    objects: tuple = ()  # () : each task's own object
    placements: tuple = ()  # (): each task's rh:defaultPlacement
    seeds: tuple = tuple(range(10))
    solver: str = "daqp"
    max_sim_time: Optional[float] = None
    video: bool = False
    plot: bool = True
    trial_timeout_s: float = 1800.0

    def to_json(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_json(cls, data: dict) -> "CampaignSpec":
        """The spec a campaign stored (``spec.json``); ValueError naming the first field that
        is not what a campaign writes (a file edited by hand)."""
        if not isinstance(data, dict):
            raise ValueError("the spec is not a mapping")
        known = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items() if k in cls.__dataclass_fields__}
        spec = cls(**known)
        number = (int, float)
        checks = {
            **{k: lambda v: all(isinstance(x, str) for x in v) for k in ("tasks", "robots", "objects", "placements")},
            "seeds": lambda v: len(v) <= MAX_SEEDS and all(type(x) is int and x >= 0 for x in v),
            "solver": lambda v: v in ("daqp", "osqp"),
            "max_sim_time": lambda v: v is None or (isinstance(v, number) and 0 < v < math.inf),
            "video": lambda v: isinstance(v, bool), "plot": lambda v: isinstance(v, bool),
            "trial_timeout_s": lambda v: isinstance(v, number) and 0 < v < math.inf,
        }
        for name, ok in checks.items():
            value = getattr(spec, name)
            if (name in ("tasks", "robots", "objects", "placements", "seeds") and not isinstance(value, tuple)) \
                    or not ok(value):
                raise ValueError(f"its {name} is not what a campaign writes")
        return spec

    def jobs(self, cells: Sequence[CellPlan]) -> list[Job]:
        return [Job(c.cell, seed, solver=self.solver, max_sim_time=self.max_sim_time, video=self.video, plot=self.plot)
                for c in cells if c.simulate for seed in self.seeds]


# ------------------------------------------------------------------------------ cells
def plan_cells(reasoner, spec: CampaignSpec) -> list[CellPlan]:
    """Every cell of ``spec`` with the knowledge base's verdict (CampaignError for an
    unknown name, a task no object is given for and none fits, or more than
    :data:`MAX_TRIALS` trials).  Without ``spec.objects`` a task is paired with its own
    object, else with every object that has what it needs (:func:`_objects_of`); with
    them, with each of them (a pair the object does not fit is a cell "not applicable")."""
    from ontology.kb import UnknownNameError
    from planner.kb_cli import default_placement, simulated_robots
    from planner.plan import OBJECT_SIDE

    kb = reasoner.kb
    try:
        for task in spec.tasks:
            reasoner.check_names(task=task)
        for robot in spec.robots:
            reasoner.check_names(robot=robot)
        for obj in spec.objects:
            reasoner.check_names(obj=obj)
    except UnknownNameError as exc:
        raise CampaignError(str(exc)) from None
    objects = {t: list(spec.objects) or _objects_of(reasoner, t) for t in spec.tasks}
    bad = [p for p in spec.placements if p not in ("near", "far", "in_room")]
    if bad:
        raise CampaignError(f"unknown placement {bad[0]!r} (known: near, far, in_room)")
    cells = [Cell(t, o, r, p) for t in spec.tasks for o in objects[t] for r in spec.robots
             for p in (spec.placements or (default_placement(kb, t),))]
    if len(cells) != len(set(cells)):
        raise CampaignError("a task, object, robot or placement is named twice")
    trials = len(cells) * len(spec.seeds)
    if trials > MAX_TRIALS:
        raise CampaignError(f"{len(cells)} cells x {len(spec.seeds)} seeds = {trials} trials: at most {MAX_TRIALS}")
    simulated = set(simulated_robots(kb))
    out = []
    for cell in cells:
        f = reasoner.feasibility(cell.task, robot=cell.robot, obj=cell.object, placement=cell.placement)
        if not f.feasible:
            object_side = any(c[-1]["step"] in OBJECT_SIDE for a in f.actions for c in a.missing)
            out.append(CellPlan(cell, False, "not applicable" if object_side else "infeasible",
                                f.explanations(), f.remedies()))
        elif cell.robot not in simulated:
            out.append(CellPlan(cell, False, "not simulated",
                                [f"{cell.robot} has no simulation model (the knowledge base says it can)"]))
        else:
            out.append(CellPlan(cell, True, "feasible"))
    return out


def _objects_of(reasoner, task: str) -> list[str]:
    """The task's own object; for a task without one, every object of the knowledge base
    that has what the task needs of an object (its features, its joint's kind and travel:
    the object side of feasibility, whichever the robot)."""
    from ontology.kb import UnknownNameError
    from planner.plan import OBJECT_SIDE

    try:
        return [reasoner.default_object(task)]
    except UnknownNameError:
        pass
    robot = reasoner.kb.robots()[0]
    fits = []
    for obj in reasoner.kb.objects():
        f = reasoner.feasibility(task, robot=robot, obj=obj)
        if not any(c[-1]["step"] in OBJECT_SIDE for a in f.actions for c in a.missing):
            fits.append(obj)
    if not fits:
        raise CampaignError(f"{task} has no object of its own and none of the knowledge base's objects has what "
                            f"it needs (add one, e.g. robohow kb add examples/wall_cupboard.yaml, or name "
                            f"objects with --objects)")
    return fits


# ----------------------------------------------------------------------------- a trial
_WORKER: dict = {}  # a worker process's knowledge base, loaded once (see worker_reasoner)


def worker_reasoner(kb_layer: Optional[str]):
    """The worker's reasoner over the shipped knowledge base and the user layer directory
    ``kb_layer`` (None: the default one), loaded at its first trial and kept (the HermiT
    result is cached on disk, the Prolog rules stay loaded)."""
    reasoner = _WORKER.get(kb_layer)
    if reasoner is None:
        from knowledge.reasoner import Reasoner
        from ontology.extension import load_layered

        reasoner = Reasoner(load_layered(kb_layer))
        _WORKER.clear()
        _WORKER[kb_layer] = reasoner
    return reasoner


def run_job(job: Job, kb_layer: Optional[str] = None) -> TrialOutput:
    """Run one trial in this process: plan it from the knowledge base, dry-run and simulate
    it, and return its record and files.  A RunError (a scene that cannot be built) is the
    trial's outcome ``error``; any other exception propagates (the executor records it as
    ``crashed``)."""
    import time

    from planner.plan import kb_plan
    from planner.runner import RunError
    from planner.trial import TrialOptions, run_plan, write_outputs

    reasoner = worker_reasoner(kb_layer)
    t0 = time.perf_counter()  # the trial's own time: the worker has its knowledge base already
    cell = job.cell
    f = reasoner.feasibility(cell.task, robot=cell.robot, obj=cell.object, placement=cell.placement)
    options = TrialOptions(solver=job.solver, max_sim_time=job.max_sim_time, video=job.video)
    try:
        plan = kb_plan(reasoner, cell.task, obj=cell.object, robot=cell.robot, placement=cell.placement, part=None,
                       feasibility=f)
        trial = run_plan(plan, robot=cell.robot, seed=job.seed, placement=cell.placement, options=options,
                         progress=lambda m: None)
    except RunError as exc:
        return TrialOutput(failed_record(job, "error", str(exc), time.perf_counter() - t0))
    if trial.refused:
        failure = trial.dry.failure
        record = failed_record(job, "refused", trial.dry.request_for_help(f"{cell.task} on {cell.object}")[0],
                               time.perf_counter() - t0)
        if failure is not None:
            record["failure_state"] = failure.state
        return TrialOutput(record, {"dry_run.json": (json.dumps(trial.dry.to_json(), indent=1) + "\n").encode()})
    with tempfile.TemporaryDirectory(prefix="robohow-trial-") as tmp:
        names = write_outputs(Path(tmp), trial, plot=job.plot)
        files = {name: (Path(tmp) / name).read_bytes() for name in names}
    record = trial_record(job, trial)
    wall = time.perf_counter() - t0  # the whole trial: planning, dry run, simulation, its files
    record["wall_time_s"] = round(wall, 3)
    record["real_time_factor"] = round(record["sim_time_s"] / wall, 2) if wall > 0 else None
    record["files"] = sorted(files)
    return TrialOutput(record, files)


def _base_record(job: Job) -> dict:
    c = job.cell
    return {"key": job.key, "cell": c.key, "task": c.task, "object": c.object, "robot": c.robot,
            "placement": c.placement, "seed": job.seed}


def failed_record(job: Job, outcome: str, cause: str, wall_time_s: float = math.nan) -> dict:
    """The record of a trial that did not run to a verdict: ``refused`` (the dry run),
    ``error`` (the scene could not be built), ``timeout``, ``crashed`` or ``interrupted``."""
    assert outcome in OUTCOMES, outcome
    return dict(_base_record(job), outcome=outcome, world_success=None, robot_success=None, verdict=None,
                failure_cause=cause[:2000], wall_time_s=None if math.isnan(wall_time_s) else round(wall_time_s, 3))


def trial_record(job: Job, trial) -> dict:
    """What a campaign keeps of a trial that ran (``trial``: planner.trial.Trial): flat
    numbers and short texts, a few hundred bytes."""
    from planner.reports import trial_metrics

    s, result = trial.summary, trial.result
    world = s["world"]["met"] if s["world"] is not None else None
    robot = bool(s["robot_success"])
    if s["interrupted"]:
        outcome = "interrupted"
    else:
        outcome = "success" if s["success"] else "failure"
    verdict = None
    if world is not None and not s["interrupted"]:
        verdict = "agree" if bool(world) == robot else ("false success" if robot else "false failure")
    last = s["transitions"][-1] if s["transitions"] else None
    rec = dict(_base_record(job), outcome=outcome, world_success=world, robot_success=robot, verdict=verdict,
               final_state=s["final_state"], sim_time_s=round(s["sim_time_s"], 4),
               loop_wall_time_s=round(s["wall_time_s"], 3), state_times=state_times(s["transitions"], trial.plan.program),
               path=[trial.plan.program.initial] + [t["to"] for t in s["transitions"]])
    if outcome == "failure" and last is not None:
        state = trial.plan.program.states.get(last["from"])
        rec["failure_state"] = last["from"]
        rec["failure_task"] = state.task if state is not None else None
        rec["failure_event"] = last["event"]
        rec["failure_cause"] = _cause(s, last)
    rec["qp_residual_max"] = _residual_max(result.trace_header, result.trace)
    hard = [(name, v) for name, v in s.get("largest_slacks", {}).items() if v.get("level") != "auxiliary"]
    rec["largest_slacks"] = dict(hard[:5])  # the summary's are largest first
    rec["faults"] = s["fault_count"]
    if s["faults"]:
        rec["first_fault"] = s["faults"][0][:300]
    rec["control_step_us"] = {k: s["controller_step_us"].get(k) for k in ("p50", "p95")}
    rec["metrics"] = trial_metrics(trial.plan.kinds, s)
    return rec


def _cause(summary: dict, last: dict) -> str:
    """Why the trial failed, in a line: the world's unmet goal when the robot said success,
    else the event and the request for help."""
    world = summary["world"]
    if summary["robot_success"] and world is not None and not world["met"]:
        unmet = [c["goal"] for c in world.get("conditions", [world]) if not c["met"]]
        return "the world says the goal is not reached: " + "; ".join(unmet)
    cause = f"{last['event']} in {last['from']}"
    if summary["faults"]:
        cause += f" ({summary['faults'][0][:200]})"
    if summary.get("help_request"):
        cause += f": {summary['help_request'][:400]}"
    return cause


def state_times(transitions: Sequence[dict], program) -> dict[str, float]:
    """Simulated seconds spent in each state (summed over its visits), by state name."""
    out: dict[str, float] = {}
    t_prev, state = 0.0, program.initial
    for tr in transitions:
        out[state] = round(out.get(state, 0.0) + tr["t"] - t_prev, 4)
        t_prev, state = tr["t"], tr["to"]
    return out


def _residual_max(header: list[str], rows: list[list]) -> dict[str, float]:
    out = {}
    for level in ("primary", "auxiliary"):
        col = f"qp.{level}_residual"
        if col in header and rows:
            i = header.index(col)
            values = [r[i] for r in rows if isinstance(r[i], float) and not math.isnan(r[i])]
            if values:
                out[level] = round(max(values), 6)
    return out


# ------------------------------------------------------------------------------ storage
class CampaignStore:
    """A campaign's directory: ``spec.json``, ``cells.json``, ``trials/<cell>/s<seed>/``
    (a trial's files, its ``trial.json`` written last, atomically), and the outputs
    (``campaign.json``, ``campaign.md``, ``report.html``).

    A directory is a campaign's when it holds ``spec.json``; a new campaign refuses a
    non-empty directory that is not one, and an existing campaign unless it is resumed."""

    def __init__(self, root: Path):
        self.root = Path(root)

    # -- opening
    def check_new(self, *, resume: bool) -> Optional[CampaignSpec]:
        """The stored spec when resuming; CampaignError when the directory cannot hold
        this campaign."""
        root = self.root
        if root.exists() and not root.is_dir():
            raise CampaignError(f"the output path {root} is not a directory")
        spec_file = root / "spec.json"
        if resume:
            if not spec_file.is_file():
                raise CampaignError(f"--resume: {root} holds no campaign (no spec.json)")
            try:
                data = read_document(spec_file)
                if not isinstance(data, dict) or data.get("format") != FORMAT:
                    raise ValueError(f"not a {FORMAT} file")
                return CampaignSpec.from_json(data["spec"])
            except (ValueError, KeyError, TypeError, AttributeError) as exc:
                raise CampaignError(f"--resume: {spec_file} is not a campaign's spec: {exc}") from None
        if root.exists() and any(p.name != LOCK_NAME for p in root.iterdir()):
            if spec_file.is_file():
                raise CampaignError(f"{root} holds a campaign: add --resume to continue it, or choose another --out")
            raise CampaignError(f"the output directory {root} is not empty and holds no campaign: choose another --out")
        parent = root.resolve()
        while not parent.exists():
            parent = parent.parent
        if not os.access(parent, os.W_OK | os.X_OK):
            raise CampaignError(f"cannot create the output directory {root}")
        return None

    @contextmanager
    def hold(self) -> Iterator[None]:
        """Hold the campaign directory for this process (``ontology.extension.directory_lock``):
        CampaignError at once when another ``robohow bench`` holds it (two would run the
        same trials and clear each other's directories)."""
        with ExitStack() as stack:
            try:  # only the taking of the lock: the campaign's own I/O errors are not "another bench"
                stack.enter_context(directory_lock(self.root, wait=False))
            except BlockingIOError:
                raise CampaignError(f"another robohow bench is running in {self.root}") from None
            yield

    def start(self, spec: CampaignSpec, cells: Sequence[CellPlan]) -> None:
        """Write the spec (keeping the campaign's id when resumed) and the cells."""
        import uuid

        self.root.mkdir(parents=True, exist_ok=True)
        (self.root / "trials").mkdir(exist_ok=True)
        ident = self.campaign_id or f"{self.root.resolve().name}-{uuid.uuid4().hex[:8]}"
        write_atomically(self.root / "spec.json",
                     json.dumps({"format": FORMAT, "id": ident, "spec": spec.to_json()}, indent=1) + "\n")
        write_atomically(self.root / "cells.json", json.dumps([asdict(c) for c in cells], indent=1) + "\n")

    @property
    def campaign_id(self) -> Optional[str]:
        """The campaign's id (its episodes are recorded under it), None before it starts."""
        try:
            return read_document(self.root / "spec.json").get("id")
        except (OSError, ValueError, AttributeError):
            return None

    # -- trials
    def trial_dir(self, job: Job) -> Path:
        return self.root / "trials" / job.cell.key / f"s{job.seed}"

    def done(self, job: Job) -> bool:
        return self._record(job) is not None

    def _record(self, job: Job) -> Optional[dict]:
        """The trial's record, or None when it has none that reads as one (a file edited
        or cut short by hand: the trial is run again)."""
        f = self.trial_dir(job) / "trial.json"
        try:
            data = read_document(f)
        except (OSError, ValueError):
            return None
        return data if isinstance(data, dict) and data.get("key") == job.key and data.get("outcome") in OUTCOMES \
            else None

    def save(self, job: Job, output: TrialOutput) -> None:
        """The trial's files, then its record (atomically: a record means the files are all there)."""
        d = self.trial_dir(job)
        if d.exists():  # what an interrupted attempt left
            shutil.rmtree(d)
        d.mkdir(parents=True)
        for name, data in output.files.items():
            if "/" in name or name.startswith("."):
                raise ValueError(f"a trial file name {name!r}")
            (d / name).write_bytes(data)
        write_atomically(d / "trial.json", json.dumps(output.record, indent=1, allow_nan=False, default=_jsonable) + "\n")

    def records(self, jobs: Iterable[Job]) -> list[dict]:
        return [r for r in map(self._record, jobs) if r is not None]


def _jsonable(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "item"):  # numpy scalars
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON")


# -------------------------------------------------------------------------- statistics
def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval of a success rate (95 % by default); (0, 1) for no trials."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def _quantile(xs: Sequence[float], q: float) -> Optional[float]:
    xs = sorted(x for x in xs if x is not None and not (isinstance(x, float) and math.isnan(x)))
    if not xs:
        return None
    k = (len(xs) - 1) * q
    lo, hi = math.floor(k), math.ceil(k)
    return round(xs[lo] + (xs[hi] - xs[lo]) * (k - lo), 4)


def aggregate(cells: Sequence[CellPlan], records: Sequence[dict], spec: CampaignSpec) -> dict:
    """``campaign.json``: the spec, every cell with its statistics, every trial, and per task
    the best robot."""
    by_cell: dict[str, list[dict]] = {}
    for r in records:
        by_cell.setdefault(r["cell"], []).append(r)
    out_cells = []
    for plan in cells:
        entry = {"key": plan.cell.key, **asdict(plan.cell), "verdict": plan.verdict, "simulated": plan.simulate}
        if not plan.simulate:
            entry.update(reasons=plan.reasons, remedies=plan.remedies)
        else:
            entry.update(_cell_stats(sorted(by_cell.get(plan.cell.key, []), key=lambda r: r["seed"]), len(spec.seeds)))
        out_cells.append(entry)
    return {"format": FORMAT, "spec": spec.to_json(), "cells": out_cells, "best": _best(out_cells),
            "trials": sorted(records, key=lambda r: (r["cell"], r["seed"]))}


def _cell_stats(recs: list[dict], planned: int) -> dict:
    judged = [r for r in recs if r["outcome"] in ("success", "failure", "refused", "error", "timeout", "crashed")]
    wins = [r for r in judged if r["outcome"] == "success"]
    lo, hi = wilson(len(wins), len(judged))
    ran = [r for r in recs if r.get("sim_time_s") is not None]
    stats = {
        "planned": planned, "done": len(recs), "trials": len(judged), "successes": len(wins),
        "success_rate": round(len(wins) / len(judged), 4) if judged else None,
        "wilson_95": [round(lo, 4), round(hi, 4)],
        "outcomes": dict(Counter(r["outcome"] for r in recs)),
        "robot_successes": sum(bool(r.get("robot_success")) for r in recs),
        "false_successes": sum(r.get("verdict") == "false success" for r in recs),
        "false_failures": sum(r.get("verdict") == "false failure" for r in recs),
        "time_s": {"p50": _quantile([r["sim_time_s"] for r in wins], 0.5),
                   "p95": _quantile([r["sim_time_s"] for r in wins], 0.95)},
        "wall_time_s_p50": _quantile([r.get("wall_time_s") for r in ran], 0.5),
        "real_time_factor_p50": _quantile([r.get("real_time_factor") for r in ran], 0.5),
        "control_step_us": {q: _quantile([(r.get("control_step_us") or {}).get(q) for r in ran], 0.5)
                            for q in ("p50", "p95")},
        "qp_residual_max": {lvl: max([r["qp_residual_max"][lvl] for r in ran if lvl in r.get("qp_residual_max", {})],
                                     default=None) for lvl in ("primary", "auxiliary")},
        "faults": sum(r.get("faults", 0) for r in ran),
        "failures": dict(Counter(_failure_line(r) for r in recs if r["outcome"] != "success").most_common()),
    }
    slacks: dict[str, float] = {}
    for r in ran:
        for name, v in r.get("largest_slacks", {}).items():
            slacks[name] = max(slacks.get(name, 0.0), v["slack"])
    stats["largest_slacks"] = dict(sorted(slacks.items(), key=lambda kv: -kv[1])[:5])
    metrics: dict[str, list] = {}
    for r in ran:
        for k, v in (r.get("metrics") or {}).items():
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                metrics.setdefault(k, []).append(v)
    stats["metrics"] = {k: {"p50": _quantile(v, 0.5), "max": round(max(v), 4), "min": round(min(v), 4), "n": len(v)}
                        for k, v in sorted(metrics.items())}
    return stats


def _failure_line(r: dict) -> str:
    if r["outcome"] == "failure":
        where = r.get("failure_state") or "?"
        task = f" ({r['failure_task']})" if r.get("failure_task") else ""
        if r.get("verdict") == "false success":
            return f"{where}{task}: the robot said success, the world did not"
        return f"{where}{task}: {r.get('failure_event', '?')}"
    if r["outcome"] == "refused":
        return f"refused by the dry run{' in ' + r['failure_state'] if r.get('failure_state') else ''}"
    return r["outcome"]


def _best(cells: list[dict]) -> list[dict]:
    """Per task (and object and placement): the simulated robot with the highest success
    rate, ties to the lower p50 time."""
    groups: dict[tuple, list[dict]] = {}
    for c in cells:
        if c["simulated"] and c.get("trials"):
            groups.setdefault((c["task"], c["object"], c["placement"]), []).append(c)
    out = []
    for (task, obj, placement), cs in sorted(groups.items()):
        def rank(c):
            t = c["time_s"]["p50"]
            return (-(c["success_rate"] or 0.0), t if t is not None else math.inf)
        top = min(cs, key=rank)
        if top["successes"]:
            out.append({"task": task, "object": obj, "placement": placement, "robot": top["robot"],
                        "success_rate": top["success_rate"], "time_s_p50": top["time_s"]["p50"],
                        "others": {c["robot"]: c["success_rate"] for c in cs if c is not top}})
    return out
