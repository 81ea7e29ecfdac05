"""The ``robohow`` command line.

Exit codes: 0 success, 1 the task ended in a failure state (or, for ``kb query``, its
time limit ran out), 2 bad input, 3 an internal error (a bug: the traceback is printed);
130 / 143 a command stopped by SIGINT / SIGTERM (:func:`planner.console.interruptible`); a run
stopped in its simulation writes what it recorded and exits 130.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from controller.language import ProgramError, json_schema, load_program
from planner.console import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_OK, CommandError, interruptible
from planner.console import err as _err
from planner.console import report_program_errors as _report


def cmd_validate(args) -> int:
    try:
        program = load_program(args.file)
    except ProgramError as exc:
        _report(exc, args.file)
        return EXIT_BAD_INPUT
    n_states = len(program.states)
    print(f"{args.file}: valid program {program.name!r} ({n_states} states, "
          f"{len(program.constraints)} constraints, {len(program.monitors)} monitors)")
    return EXIT_OK


def cmd_schema(args) -> int:
    print(json.dumps(json_schema(), indent=2))
    return EXIT_OK


@interruptible
def cmd_run(args) -> int:
    from planner import outputs
    from planner.kb_cli import open_reasoner
    from planner.plan import resolve_run
    from planner.runner import RunError
    from planner.trial import TrialOptions, check_geometry, simulate_trial, write_outputs

    reasoner = open_reasoner(args)
    plan = resolve_run(args, reasoner)
    if isinstance(plan, int):
        return plan
    for note in plan.notes:
        _err(note)
    label = f"{plan.task}-{plan.object}"
    out = Path(args.out) if args.out else Path("runs") / f"{label}-{args.robot}-seed{args.seed}-{time.strftime('%Y%m%d-%H%M%S')}"
    problem = outputs.output_problem(out, overwrite=args.overwrite)
    if problem:
        _err(problem)
        return EXIT_BAD_INPUT
    options = TrialOptions(solver=args.solver, max_sim_time=args.max_time, video=args.video, gui=args.gui,
                           hide_object=args.hide_object, check_geometry=not args.no_feasibility_check)
    try:
        trial = check_geometry(plan, robot=args.robot, seed=args.seed, placement=args.placement, options=options)
    except RunError as exc:
        _err(str(exc))
        return EXIT_BAD_INPUT
    if trial.dry_skipped:
        _err(trial.dry_skipped)
    if trial.refused:  # the geometry before the physics (planner.dry_run)
        what = f"{plan.task} on {plan.object}" if plan.program_source == "knowledge base" \
            else f"the program {plan.program.name!r}"
        lines = trial.dry.request_for_help(what)
        _err(lines[0])
        print("\n".join(lines[1:]), file=sys.stderr)
        return EXIT_FAILED
    if trial.dry is not None and not args.quiet:
        _err(trial.dry.summary())
    try:  # Ctrl-C or SIGTERM in the simulation ends the run where it is (interrupted)
        simulate_trial(trial, options, progress=None if not args.quiet else (lambda m: None))
    except RunError as exc:
        _err(str(exc))
        return EXIT_BAD_INPUT
    try:
        outputs.prepare(out, overwrite=args.overwrite)
    except OSError as exc:
        _err(f"cannot create output directory {out}: {exc.strerror or exc}")
        return EXIT_BAD_INPUT
    files = write_outputs(out, trial)
    result, summary, world = trial.result, trial.summary, trial.summary["world"]
    path = " -> ".join([plan.program.initial] + [tr["to"] for tr in result.transitions])
    verdict = "SUCCESS" if trial.success else ("INTERRUPTED" if result.interrupted else "FAILURE")
    print(f"{verdict}: {path} in {result.sim_time_s:.2f} s simulated ({result.wall_time_s:.1f} s wall)")
    if world is not None:
        for c in world.get("conditions", [world]):
            print(f"  world: {c['goal']}: measured {c['value']:.4f} -> {'met' if c['met'] else 'NOT met'}"
                  if c["value"] is not None else f"  world: {c['goal']}: not measured")
        if result.success and not world["met"]:
            print("  the robot's monitors said it succeeded, but the world says the goal is not reached")
    if summary["help_request"]:
        print(f"  REQUEST FOR HELP: {summary['help_request']}")
    for k, v in sorted(result.scene_values.items()):
        if not k.startswith("robot/"):
            print(f"  {k} = {v:.4f}")
    print(f"outputs in {out}/ ({', '.join(files)})")
    if result.interrupted:
        return EXIT_INTERRUPTED
    return EXIT_OK if trial.success else EXIT_FAILED


def _seconds(text: str) -> float:
    import math

    from planner.runner import MAX_SIM_TIME

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of seconds: {text}") from None
    if not (math.isfinite(value) and 0 < value <= MAX_SIM_TIME):
        raise argparse.ArgumentTypeError(f"a time budget is in (0, {MAX_SIM_TIME:g}] s, not {text}")
    return value


def _seed(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed is a non-negative integer, not {text}")
    return value


def _positive(kind):
    """An argparse type: a positive ``kind`` (int or float), finite."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text}") from None
        if not (value > 0 and value != float("inf")):
            raise argparse.ArgumentTypeError(f"must be positive, not {text}")
        return value

    parse.__name__ = kind.__name__
    return parse


class _Given(argparse.Action):
    """Store the value and note that it was given (``args.<dest>_given``): ``feasible
    --placement near`` names a scene to dry-run, the default does not."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        setattr(namespace, f"{self.dest}_given", True)


def build_parser() -> argparse.ArgumentParser:
    from planner import kb_cli, kb_query

    p = argparse.ArgumentParser(prog="robohow", description=(
        "Knowledge-driven robot tasks: ask the knowledge base what a robot can do, emit the "
        "task as a constraint-based program and run it in simulation."))
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    kb_opt = argparse.ArgumentParser(add_help=False)
    kb_opt.add_argument("--kb", metavar="DIR", help="user knowledge-base layer (default $ROBOHOW_KB, "
                        "else ~/.local/share/robohow/kb)")
    task_opt = argparse.ArgumentParser(add_help=False)
    task_opt.add_argument("task", help="task: open_drawer, open_door, operate_printer, roll_dough (robohow kb tasks)")
    task_opt.add_argument("--object", help="object acted on (default: the task's own; robohow kb objects)")
    task_opt.add_argument("--part", help="the part acted on, for an object with several alike (a chest's "
                          "drawers; default: the object's rh:defaultPart)")
    task_opt.add_argument("--placement", choices=("near", "far", "in_room"), default=None, action=_Given,
                          help="near: the object in the robot's reach; far: 1.5-3 m away, the robot "
                          "goes there first (with the knowledge base's navigate action); in_room: in the task's "
                          "room, out of the robot's view (default: the task's rh:defaultPlacement, else near)")

    r = sub.add_parser("run", parents=[kb_opt, task_opt], help="check feasibility, then run a task in simulation",
                       description="Run TASK (open_drawer, or drawer for short) in simulation: the knowledge "
                       "base checks that the robot can do it (else exit 1 with a request for help), emits its "
                       "program, a kinematic dry run checks that the scene's geometry allows it (else exit 1 with "
                       "the reason) and the simulation builds the object from its model.")
    r.add_argument("--robot", default="panda", help="robot (default panda; simulated: panda, pr2, tiago, talos and added ones: robohow kb robots)")
    r.add_argument("--program", help="run this task program (JSON or YAML) instead of the one the knowledge base emits")
    r.add_argument("--no-feasibility-check", action="store_true",
                   help="run even when the knowledge base says the robot cannot (the simulation may "
                   "measure what the real robot does not), and without the kinematic dry run first")
    r.add_argument("--seed", type=_seed, default=0, help="scene randomisation seed, ≥ 0 (default 0)")
    r.add_argument("--max-time", type=_seconds, default=None, metavar="S",
                   help="simulated-time budget [s] (default: the sum of the state timeouts + 1; at most 1800)")
    r.add_argument("--out", help="output directory (default runs/<task>-<object>-<robot>-seed<N>-<time>); "
                   "it must be empty or new")
    r.add_argument("--overwrite", action="store_true", help="clear a non-empty --out directory first")
    r.add_argument("--gui", action="store_true", help="open a PyBullet window")
    r.add_argument("--video", action="store_true", help="also write run.gif")
    r.add_argument("--hide-object", action="store_true",
                   help="a test of failure: the task's object is invisible to every camera (it is still there to touch)")
    r.add_argument("--solver", default="daqp", choices=("daqp", "osqp"), help="QP back end (default daqp)")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.set_defaults(func=cmd_run)

    f = sub.add_parser("feasible", parents=[kb_opt, task_opt], help="can a robot do a task? (exit 0 yes, 1 no)",
                       description="Exit 0 when the robot can do the task, 1 when it cannot (with the chains "
                       "of what is missing), 2 for bad input. With --robot all: the matrix over every robot "
                       "(exit 0 when at least one can). With --placement or --seed (a scene) and one simulated "
                       "robot, a feasible answer is then checked by a kinematic dry run of the program in that "
                       "scene (exit 1 with the reason when the geometry does not allow it).")
    f.add_argument("--robot", required=True, help="robot, or all")
    f.add_argument("--seed", type=_seed, default=None,
                   help="the scene's seed for the dry run (default 0 when --placement is given)")
    f.add_argument("--json", action="store_true", help="JSON output")
    f.set_defaults(func=kb_cli.cmd_feasible)

    a = sub.add_parser("actions", parents=[kb_opt, task_opt], help="the ordered actions of a task for an object")
    a.add_argument("--robot", default=None,
                   help="the actions as this robot does them (its capabilities' variants: a legged robot walks)")
    a.add_argument("--json", action="store_true", help="JSON output")
    a.set_defaults(func=kb_cli.cmd_actions)

    sp = sub.add_parser("spec", parents=[kb_opt, task_opt], help="print the task program the knowledge base emits",
                        description="Print the task-language program (JSON, as run --program takes) of TASK "
                        "bound to the object, for a robot that can do it (else exit 1 with what is missing).")
    sp.add_argument("--robot", required=True, help="robot")
    sp.add_argument("--out", help="write the program to this file instead of standard output")
    sp.add_argument("--action", help="only this action of the task (robohow actions TASK lists them): a one-state program")
    sp.set_defaults(func=kb_cli.cmd_spec)

    k = sub.add_parser("kb", help="inspect and extend the knowledge base")
    ksub = k.add_subparsers(dest="kb_command", required=True, metavar="KB_COMMAND")
    for what, text in (("robots", "platforms"), ("objects", "object models"), ("tasks", "tasks and their actions")):
        kl = ksub.add_parser(what, parents=[kb_opt], help=f"list the {text}")
        kl.add_argument("--json", action="store_true", help="JSON output")
        kl.set_defaults(func=kb_cli.cmd_kb_list, what=what)
    kq = ksub.add_parser("query", parents=[kb_opt], help="run a read-only SPARQL query (prefix rh: predefined)",
                         description="Run a SPARQL SELECT, ASK, CONSTRUCT or DESCRIBE query (the store is "
                         "read-only: updates, SERVICE and FROM are refused) and print the rows as they come, "
                         "at most --limit of them, for at most --timeout seconds (then exit 1).")
    kq.add_argument("sparql", help='e.g. "SELECT ?c WHERE { rh:panda rh:hasCapability ?c }"')
    kq.add_argument("--json", action="store_true", help="JSON output (an array of rows)")
    kq.add_argument("--limit", type=_positive(int), default=1000, metavar="N",
                    help="print at most N rows (default 1000; a cut is said on standard error)")
    kq.add_argument("--timeout", type=_positive(float), default=10.0, metavar="S",
                    help="stop after S seconds, exit 1 (default 10)")
    kq.set_defaults(func=kb_query.cmd_kb_query)
    kadd = ksub.add_parser("add", parents=[kb_opt], help="add objects or a robot (Turtle/OWL, or YAML) to the user layer",
                           description="Check new object models (required features, unit versors, known joint "
                           "types) or a robot's platform model (framework, components, frames, its URDF), their "
                           "consistency with HermiT and that the simulation can use them, and store the file in "
                           "the user layer; a rejected file exits 2 and leaves the layer as it was.")
    kadd.add_argument("file", help="object or platform file: .ttl, .owl or .yaml (see examples/)")
    kadd.set_defaults(func=kb_cli.cmd_kb_add)
    krm = ksub.add_parser("remove", parents=[kb_opt], help="remove an added object or robot from the user layer",
                          description="Delete the user-layer file of an object or robot added with kb add "
                          "(refused for shipped ones and when another layer file needs it).")
    krm.add_argument("name", help="object or robot name (robohow kb objects, robohow kb robots)")
    krm.set_defaults(func=kb_cli.cmd_kb_remove)

    from planner import bench_cli

    bench_cli.add_parser(sub, [kb_opt])

    v = sub.add_parser("validate", help="validate a task program")
    v.add_argument("file")
    v.set_defaults(func=cmd_validate)

    s = sub.add_parser("schema", help="print the JSON Schema of task programs")
    s.set_defaults(func=cmd_schema)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command as typed (a campaign records it)
    try:
        return args.func(args)
    except CommandError as exc:
        _err(str(exc))
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # e.g. `robohow schema | head`
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except Exception:  # a bug, not a failed task (1) nor bad input (2)
        import traceback

        traceback.print_exc()
        _err("internal error (the traceback above); please report it")
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
