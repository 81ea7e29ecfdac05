"""``robohow bench``: run a campaign (``planner.campaign``) and write its outputs.

Exit 0 when the campaign ran to its end (its trials' failures are its results), 2 for bad
input, 130 / 143 when interrupted (the finished trials are kept: ``--resume`` goes on).
"""
from __future__ import annotations

import json
import shlex
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

from planner.console import EXIT_OK, CommandError, interruptible
from planner.console import err as _err

__all__ = ["cmd_bench", "Progress", "write_outputs"]

GRID_OPTIONS = ("tasks", "robots", "objects", "placements", "seeds")
EPISODES_EVERY_S = 30.0  #: s between rewrites of a running campaign's episodes file


class Progress:
    """A progress line on standard error: trials done of all, the rate, the time left and
    the last trial; redrawn in place on a terminal, a line per trial otherwise.

    The time left is each remaining trial's expected wall time (the mean of its cell's
    finished trials, else of its robot's, else of all), summed over ``workers`` in parallel:
    a campaign whose slow cells come last (TALOS' printer) is not read off a mean rate."""

    def __init__(self, remaining: Sequence, done: int = 0, *, workers: int = 1, stream=None, quiet: bool = False):
        self.remaining = {job.key: job for job in remaining}
        self.total, self.done, self.new = len(remaining) + done, done, 0
        self.workers = max(1, workers)
        self.stream = stream or sys.stderr
        self.quiet = quiet
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.monotonic()
        self._walls: dict[str, list] = {}  # cell key, robot, "" -> finished trials' wall times

    def update(self, record: dict) -> None:
        self.done += 1
        self.new += 1
        self.remaining.pop(record["key"], None)
        wall = record.get("wall_time_s")
        if wall is not None:
            for k in (record["cell"], record["robot"], ""):
                self._walls.setdefault(k, []).append(float(wall))
        if self.quiet:
            return
        elapsed = time.monotonic() - self.t0
        rate = self.new / elapsed if elapsed > 0 else 0.0
        width = 24
        filled = int(width * self.done / self.total) if self.total else width
        bar = "#" * filled + "." * (width - filled)
        line = (f"[{bar}] {self.done}/{self.total} trials, {rate * 60:.1f}/min, "
                f"{_duration(self.time_left())} left | {record['key']}: {record['outcome']}")
        if self.tty:
            print("\r" + line[:160].ljust(160), end="", file=self.stream, flush=True)
        else:
            print(line, file=self.stream, flush=True)

    def time_left(self) -> float:
        """Seconds the remaining trials are expected to take (nan before any finished)."""
        if not self._walls.get(""):
            return float("nan")
        total = 0.0
        for job in self.remaining.values():
            seen = self._walls.get(job.cell.key) or self._walls.get(job.cell.robot) or self._walls[""]
            total += sum(seen) / len(seen)
        return total / self.workers

    def finish(self) -> None:
        if self.tty and not self.quiet and self.new:
            print(file=self.stream, flush=True)


def _duration(s: float) -> str:
    if s != s:  # nan: no rate yet
        return "?"
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else (f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s")


def write_episodes_now(store, cells, spec, layer: Path, records: Optional[list] = None) -> Path:
    """The campaign's episodes file as its records are now (``records``: the store's, when
    the caller has read them already; ontology.episodes)."""
    from ontology.episodes import programs_of, write_episodes

    records = store.records(spec.jobs(cells)) if records is None else records
    return write_episodes(layer, store.campaign_id, records,
                          programs=programs_of(store.root, [c.cell.key for c in cells if c.simulate]))


def write_outputs(store, cells, spec, *, command: str, layer: Optional[Path] = None) -> dict:
    """campaign.json, campaign.md and report.html from what the store holds now, and the
    trials as episodes in the knowledge base's episodes layer of ``layer``."""
    from ontology.extension import write_atomically
    from planner.campaign import aggregate
    from planner.campaign_html import html_report
    from planner.campaign_report import markdown

    records = store.records(spec.jobs(cells))
    campaign = aggregate(cells, records, spec)
    campaign["command"] = command
    campaign["id"] = store.campaign_id
    if layer is not None:
        campaign["episodes"] = str(write_episodes_now(store, cells, spec, layer, records))
    write_atomically(store.root / "campaign.json", json.dumps(campaign, indent=1, allow_nan=False) + "\n")
    write_atomically(store.root / "campaign.md", markdown(campaign, command=command))
    write_atomically(store.root / "report.html", html_report(campaign, store.root))
    return campaign


@interruptible
def cmd_bench(args) -> int:
    from planner.campaign import CampaignError, CampaignSpec, CampaignStore, parse_seeds, plan_cells
    from planner.kb_cli import layer_dir, open_reasoner

    out = Path(args.out) if args.out else Path("campaigns") / time.strftime("%Y%m%d-%H%M%S")
    store = CampaignStore(out)
    try:
        stored = store.check_new(resume=args.resume)
        if stored is not None:
            given = {k: getattr(args, k) for k in GRID_OPTIONS if getattr(args, k) is not None}
            if given:
                raise CampaignError(f"--resume continues the campaign in {out} as it was started; "
                                    f"drop {', '.join('--' + k for k in given)}")
            spec = stored
        else:
            if not args.tasks:
                raise CampaignError("name the tasks: --tasks open_drawer ... (robohow kb tasks)")
            spec = CampaignSpec(tasks=tuple(args.tasks), robots=tuple(args.robots or ()),
                                objects=tuple(args.objects or ()), placements=tuple(args.placements or ()),
                                seeds=tuple(parse_seeds(args.seeds or "0-9")), solver=args.solver,
                                max_sim_time=args.max_time, video=args.video, plot=not args.no_plots,
                                trial_timeout_s=args.trial_timeout)
    except CampaignError as exc:
        raise CommandError(str(exc)) from None
    reasoner = open_reasoner(args)
    if not spec.robots:  # every robot the knowledge base knows: the ones not simulated are a result too
        from dataclasses import replace

        spec = replace(spec, robots=tuple(reasoner.kb.robots()))
    try:
        cells = plan_cells(reasoner, spec)
    except CampaignError as exc:
        raise CommandError(str(exc)) from None
    layer = layer_dir(args)
    executor = _executor(args, str(layer), spec)  # before anything is written: a bad --ray leaves nothing
    try:
        with store.hold():  # one robohow bench at a time in a campaign directory
            if store.check_new(resume=args.resume) != stored:  # another one got in before the lock
                raise CampaignError(f"{out} changed while this campaign was being planned; run it again")
            return _run(args, store, spec, cells, executor, layer, resumed=stored is not None)
    except CampaignError as exc:
        raise CommandError(str(exc)) from None
    finally:
        executor.close()


def _run(args, store, spec, cells, executor, layer: Path, *, resumed: bool) -> int:
    out = store.root
    jobs = spec.jobs(cells)
    store.start(spec, cells)
    todo = [j for j in jobs if not store.done(j)]
    sim = sum(c.simulate for c in cells)
    _err(f"{len(cells)} cells: {sim} to simulate ({len(jobs)} trials), "
         f"{len(cells) - sim} not (the knowledge base's reasons go into the report)"
         + (f"; resuming: {len(jobs) - len(todo)} trials done, {len(todo)} to run" if resumed else ""))
    command = "robohow " + " ".join(shlex.quote(a) for a in (args.argv or ["bench"]))
    progress = Progress(todo, len(jobs) - len(todo), workers=getattr(executor, "size", None)
                        or getattr(executor, "slots", 1), quiet=args.quiet)

    last_episodes = [time.monotonic()]

    def on_done(job, output) -> None:
        store.save(job, output)
        progress.update(output.record)
        if time.monotonic() - last_episodes[0] >= EPISODES_EVERY_S:  # the experience kept current
            write_episodes_now(store, cells, spec, layer)
            last_episodes[0] = time.monotonic()

    try:
        executor.run(todo, on_done)
    except BaseException:  # Ctrl-C, SIGTERM: keep what finished, say where it is
        progress.finish()
        write_outputs(store, cells, spec, command=command, layer=layer)
        _err(f"stopped: {progress.done}/{len(jobs)} trials recorded in {out}; continue with "
             f"robohow bench --out {shlex.quote(str(out))} --resume")
        raise
    progress.finish()
    campaign = write_outputs(store, cells, spec, command=command, layer=layer)
    _print_matrix(campaign)
    print(f"outputs in {out}/ (campaign.json, campaign.md, report.html, trials/); "
          f"{len(campaign['trials'])} episodes in {campaign['episodes']}")
    return EXIT_OK


def _executor(args, kb_layer: str, spec):
    from planner.campaign import CampaignError
    from planner.executors import LocalPool, RayExecutor

    try:
        if args.ray:
            return RayExecutor(args.ray, kb_layer=kb_layer, timeout_s=spec.trial_timeout_s, workers=args.workers)
        return LocalPool(args.workers or 1, kb_layer=kb_layer, timeout_s=spec.trial_timeout_s,
                         memory_limit_mb=1024 * args.worker_memory)
    except CampaignError as exc:
        raise CommandError(str(exc)) from None


def _print_matrix(campaign: dict) -> None:
    from planner.campaign_report import cell_text

    for c in campaign["cells"]:
        print(f"{c['task']:16s} {c['object']:18s} {c['robot']:8s} {c['placement']:8s} {cell_text(c)}")


def add_parser(sub, parents) -> None:
    """The ``bench`` subcommand (planner.cli.build_parser)."""
    from planner.cli import _positive, _seconds

    b = sub.add_parser("bench", parents=parents, help="run a benchmark campaign: tasks x robots x seeds",
                       description="Run every trial of tasks x objects x robots x placements x seeds: the "
                       "knowledge base is asked first, once per cell (infeasible cells are reported with "
                       "their reason, not simulated); the trials run in --workers local processes that keep "
                       "their knowledge base, or as Ray tasks (--ray). Each trial's result is written as it "
                       "finishes; --resume continues a stopped campaign. Writes campaign.json, campaign.md "
                       "and report.html.")
    b.add_argument("--tasks", nargs="+", metavar="TASK", help="tasks (robohow kb tasks)")
    b.add_argument("--robots", nargs="+", metavar="ROBOT",
                   help="robots (default: every robot of the knowledge base; robohow kb robots)")
    b.add_argument("--objects", nargs="+", metavar="OBJECT",
                   help="objects, each with every task (default: each task's own, or for a task without "
                   "one every object that has what it needs)")
    b.add_argument("--placements", nargs="+", choices=("near", "far", "in_room"),
                   help="placements (default: each task's own)")
    b.add_argument("--seeds", help="seeds: 0-9, 1,3,5 (default 0-9)")
    b.add_argument("--workers", type=_positive(int), default=None, metavar="K",
                   help="local worker processes (default 1; with --ray: at most K trials at once)")
    b.add_argument("--ray", metavar="ADDRESS",
                   help="run the trials as Ray tasks on the cluster at ADDRESS (ray.init(address=...); "
                   "'auto' for the one this machine belongs to, 'local' to start one here); needs "
                   "pip install 'robohow[cluster]'")
    b.add_argument("--out", help="campaign directory (default campaigns/<time>)")
    b.add_argument("--resume", action="store_true", help="continue the campaign in --out (its own grid)")
    b.add_argument("--trial-timeout", type=_positive(float), default=1800.0, metavar="S",
                   help="wall seconds one trial may take (default 1800), then it is recorded as a timeout")
    b.add_argument("--worker-memory", type=_positive(float), default=6.0, metavar="GB",
                   help="resident memory a local worker may use (default 6); a trial past it is stopped and "
                   "recorded as crashed")
    b.add_argument("--max-time", type=_seconds, default=None, metavar="S",
                   help="simulated-time budget of each trial (default: its program's)")
    b.add_argument("--video", action="store_true", help="record each trial's run.gif")
    b.add_argument("--no-plots", action="store_true", help="no expressions.png per trial (faster)")
    b.add_argument("--solver", default="daqp", choices=("daqp", "osqp"), help="QP back end (default daqp)")
    b.add_argument("--quiet", action="store_true", help="no progress line")
    b.set_defaults(func=cmd_bench)
