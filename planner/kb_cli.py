"""The knowledge-base commands of ``robohow``: ``kb``, ``actions``, ``feasible``, ``spec``,
and the feasibility check and request for help of ``run``.

Each command that may start HermiT ends on SIGINT / SIGTERM with one line and exit 130 /
143 (:func:`planner.console.interruptible`); ``run`` handles its interrupts itself.

Every command reads the shipped ontology plus the user layer (``--kb DIR``, else
``$ROBOHOW_KB``, else the user data directory; see :mod:`ontology.extension`).
"""
from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Optional

from planner.console import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, CommandError, interruptible
from planner.console import err as _err
from planner.console import err as _note  # progress and notes go to standard error too


def layer_dir(args) -> Path:
    from ontology.extension import default_layer_dir

    path = Path(args.kb) if getattr(args, "kb", None) else default_layer_dir()
    if path.exists() and not path.is_dir():
        raise CommandError(f"the knowledge-base layer {path} is not a directory")
    return path


def load_kb(args):
    """The knowledge base: shipped ontology + user layer, reasoned (from the cache when it
    can); a layer file that changes shipped facts is bad input (exit 2) naming the file
    and how to remove it."""
    from ontology.extension import load_layered
    from ontology.kb import KnowledgeBaseError

    try:
        return load_layered(layer_dir(args), progress=_note)
    except KnowledgeBaseError as exc:
        raise CommandError(str(exc)) from None


def open_reasoner(args):
    from knowledge.reasoner import Reasoner
    from ontology.kb import KnowledgeBaseError

    kb = load_kb(args)
    try:
        return Reasoner(kb)
    except KnowledgeBaseError as exc:
        raise CommandError(str(exc)) from None


def _names(reasoner, args, *, robot: bool = True, allow_all: bool = False) -> None:
    """Check the task, object and robot names (exit 2 with the known ones); ``all`` is a
    robot name only where ``allow_all``."""
    from ontology.kb import UnknownNameError

    if robot and args.robot == "all" and not allow_all:
        raise CommandError(f"{args.command} needs one robot, not all")
    try:
        reasoner.check_names(task=args.task, obj=getattr(args, "object", None),
                             robot=args.robot if robot and args.robot != "all" else None)
        obj = getattr(args, "object", None) or reasoner.default_object(args.task)  # one to act on
        if getattr(args, "part", None) is not None:  # a part of the object acted on
            known = reasoner.parts(obj)
            if args.part not in known:
                raise UnknownNameError(f"{obj} has no part {args.part!r} with features of its own "
                                       f"(its parts: {', '.join(known) or 'none: it has one'})")
    except UnknownNameError as exc:
        raise CommandError(str(exc)) from None
    if hasattr(args, "placement") and args.placement is None:  # the task's own, else near
        args.placement = default_placement(reasoner.kb, args.task)


def default_placement(kb, task: str) -> str:
    """The task's rh:defaultPlacement, else ``near``."""
    from ontology.kb import RH

    placement = kb.graph.value(RH[task], RH.defaultPlacement)
    return kb.name(placement) if placement is not None else "near"


def _dump(data) -> None:
    print(json.dumps(data, indent=2, ensure_ascii=False))


# ------------------------------------------------------------------------------------------
# robohow kb ...
# ------------------------------------------------------------------------------------------
@interruptible
def cmd_kb_list(args) -> int:
    kb = load_kb(args)
    rows = _listing(kb, args.what)
    if args.json:
        _dump(rows)
        return EXIT_OK
    width = max((len(r["name"]) for r in rows), default=0)
    for r in rows:
        extra = {"robots": lambda r: ("simulated" if r["simulated"] else "reasoning only")
                 + f"; {len(r['capabilities'])} capabilities"
                 + ("" if r["layer"] == "shipped" else f"; from {r['layer']}"),
                 "objects": lambda r: f"{', '.join(r['classes'])}; frames {r['scene_name']}/..."
                 + ("" if r["layer"] == "shipped" else f"; from {r['layer']}"),
                 "tasks": lambda r: f"on {r['default_object']}; actions: {', '.join(r['actions'])}"}[args.what](r)
        print(f"{r['name']:<{width}}  {r['label']}  ({extra})")
    return EXIT_OK


def _listing(kb, what: str) -> list[dict]:
    from rdflib import RDF, RDFS

    from ontology.kb import RH

    g = kb.graph

    def label(node) -> str:
        return str(g.value(node, RDFS.label) or kb.name(node))

    if what == "robots":
        simulated = simulated_robots(kb)
        layer_of = _layer_of(kb, "robot")
        return [{"name": n, "label": label(kb.iri(n)), "simulated": n in simulated,
                 "layer": layer_of.get(n, "shipped"),
                 "capabilities": kb.capabilities(n)} for n in kb.robots()]
    if what == "objects":
        layer_of = _layer_of(kb, "object")
        rows = []
        for n in kb.objects():
            node = kb.iri(n)
            classes = _most_specific(g, [c for c in g.objects(node, RDF.type) if str(c).startswith(str(RH))])
            rows.append({"name": n, "label": label(node), "classes": [kb.name(c) for c in classes],
                         "scene_name": str(g.value(node, RH.sceneName) or n),
                         "layer": layer_of.get(n, "shipped")})
        return rows
    tasks = []
    for n in kb.tasks():
        node = kb.iri(n)
        default = g.value(node, RH.defaultObject)
        tasks.append({"name": n, "label": label(node),
                      "default_object": kb.name(default) if default is not None else None,
                      "actions": kb.actions(n)})
    return tasks


def _most_specific(g, classes: list) -> list:
    """The classes of ``classes`` that no other one specialises (asserted and inferred types
    both: a chest is a ChestOfDrawers and, by HermiT, PullOpenable), by name."""
    from rdflib import RDFS

    supers = {c: set(g.transitive_objects(c, RDFS.subClassOf)) - {c} for c in classes}
    return sorted((c for c in classes if not any(c in supers[d] for d in classes if d != c)), key=str)


def _layer_of(kb, kind: str) -> dict[str, str]:
    """Object (``kind="object"``) or robot name -> the user-layer file that describes it
    (shipped ones are absent)."""
    from ontology.extension import layer_entries
    from ontology.kb import SHIPPED_FILES

    shipped = {p.resolve() for p in SHIPPED_FILES}
    entries = layer_entries([p for p in kb.paths if p.resolve() not in shipped])
    return {name: str(e.path) for name, e in entries.items() if e.kind == kind}


@interruptible
def cmd_kb_add(args) -> int:
    from knowledge.reasoner import Reasoner
    from ontology.extension import ExtensionError, add_file
    from ontology.kb import KnowledgeBaseError

    path = Path(args.file)
    try:
        result = add_file(path, layer_dir=layer_dir(args), check=_usable)
    except ExtensionError as exc:
        _err(f"{path}: rejected, the knowledge base is unchanged:")
        for e in exc.errors:
            print(f"  - {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (KnowledgeBaseError, OSError) as exc:  # no Java, a broken layer file, a full disk
        raise CommandError(f"{path}: not added: {exc}") from None
    kind = "robot" if result.robots else "object"
    print(f"added {kind}{'s' if len(result.names) > 1 else ''} {', '.join(result.names)} "
          f"to the user knowledge base ({result.path})")
    try:
        if result.robots:
            _print_what_robots_can_do(Reasoner(result.kb), result.robots)
        else:
            _print_what_is_feasible(Reasoner(result.kb), result.objects)
    except KnowledgeBaseError as exc:  # stored all the same; only the summary is missing
        _note(f"cannot say which tasks are feasible on it: {exc}")
    return EXIT_OK


def _print_what_is_feasible(reasoner, objects: list[str]) -> None:
    """For each new object, the tasks that bind to it and the robots that can do them."""
    kb = reasoner.kb
    simulated = simulated_robots(kb)
    for obj in objects:
        runnable = buildable(kb, obj) is None
        for task in kb.tasks():
            rows = reasoner.matrix(task, obj=obj)
            if all(any(c[-1]["step"] == "no_feature" for a in f.actions for c in a.missing) for f in rows):
                continue  # the object has nothing this task binds
            able = [f.robot for f in rows if f.feasible]
            if able:
                runs = [r for r in able if r in simulated] if runnable else []
                print(f"  {task} on {obj}: feasible with {', '.join(able)}"
                      + (f"; try: robohow run {task} --object {obj} --robot {runs[0]}" if runs
                         else "" if runnable else " (for reasoning: the simulation cannot build it yet)"))
            else:
                first = next((f for f in rows if f.robot in simulated), rows[0])
                print(f"  {task} on {obj}: not feasible with any robot; for {first.robot}:")
                for line in first.explanations():
                    print(f"    - {line}")


def _print_what_robots_can_do(reasoner, robots: list[str]) -> None:
    """For each new robot, each task on its default object: feasible, or the first reason not."""
    from ontology.kb import UnknownNameError

    kb = reasoner.kb
    simulated = simulated_robots(kb)
    for robot in robots:
        print(f"  {robot}: " + ("simulated" if robot in simulated else "for reasoning only (no simulation model)")
              + f"; {len(kb.capabilities(robot))} capabilities")
        for task in kb.tasks():
            try:
                f = reasoner.feasibility(task, robot=robot)
            except UnknownNameError:  # a task with no object of its own
                print(f"  {task}: name an object: robohow feasible {task} --robot {robot} --object OBJECT")
                continue
            if f.feasible:
                runs = robot in simulated and buildable(kb, f.object) is None
                print(f"  {task} on {f.object}: feasible"
                      + (f"; try: robohow run {task} --robot {robot}" if runs else ""))
            else:
                lines = f.explanations()
                print(f"  {task} on {f.object}: not feasible" + (f": {lines[0]}" if lines else ""))


@interruptible
def cmd_kb_remove(args) -> int:
    from ontology.extension import ExtensionError, remove_entry
    from ontology.kb import KnowledgeBaseError

    try:
        entry = remove_entry(args.name, layer_dir=layer_dir(args))
    except ExtensionError as exc:
        _err(f"{args.name}: not removed, the knowledge base is unchanged:")
        for e in exc.errors:
            print(f"  - {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (KnowledgeBaseError, OSError) as exc:
        raise CommandError(f"{args.name}: not removed: {exc}") from None
    print(f"removed {entry.kind} {args.name} from the user knowledge base ({entry.path})")
    return EXIT_OK


def _usable(kb, added) -> list[str]:
    """What the simulation needs of a new file (``added``: an
    :class:`ontology.extension.AddResult`): an object with geometry must build, a robot
    with a simulation model must set up (else it could be planned but not run); one
    without is for reasoning only."""
    from ontology.kb import RH

    problems = []
    for robot in added.robots:
        if kb.graph.value(RH[robot], RH.urdfPath) is None:
            continue
        why = settable(kb, robot)
        if why:
            problems.append(f"the simulation cannot set it up: {why}")
    for obj in added.objects:
        has_geometry = any(True for link in kb.graph.objects(RH[obj], RH.hasLink)
                           for _ in kb.graph.objects(link, RH.hasShape))
        if not has_geometry:
            continue
        why = buildable(kb, obj)
        if why:
            problems.append(why)
    return problems


# ------------------------------------------------------------------------------------------
# robohow actions / feasible / spec
# ------------------------------------------------------------------------------------------
@interruptible
def cmd_actions(args) -> int:
    from ontology.kb import KnowledgeBaseError

    reasoner = open_reasoner(args)
    _names(reasoner, args, robot=getattr(args, "robot", None) is not None)
    try:
        data = reasoner.actions(args.task, obj=args.object, placement=args.placement, part=args.part,
                                robot=getattr(args, "robot", None))
    except KnowledgeBaseError as exc:
        raise CommandError(str(exc)) from None
    if args.json:
        _dump(data)
        return EXIT_OK
    print(f"{data['task']} on {data['object']}:")
    for i, a in enumerate(data["actions"], 1):
        print(f"  {i}. {a['name']}  (requires {', '.join(a['requires']) or 'nothing'})")
        for b in a["bound"]:
            print(f"       {b['role']:<16} <- {b['feature']} in {b['frame']}")
        unbound = sorted(set(r for r in a["roles"] if r[0].isupper()) - {b["role"] for b in a["bound"]})
        for r in unbound:
            print(f"       {r:<16} <- NOT PROVIDED by {data['object']}")
    return EXIT_OK


def recorded_experience(args, f):
    """What the episodes layer (``ontology.episodes``) recorded of this task, object,
    robot and placement."""
    from ontology.episodes import EpisodeError, experience, load_episodes

    try:
        graph = load_episodes(layer_dir(args))
    except EpisodeError as exc:
        raise CommandError(str(exc)) from None
    return experience(graph, task=f.task, obj=f.object, robot=f.robot, placement=args.placement)


def print_feasibility(f, *, file=None) -> None:
    file = file or sys.stdout
    verdict = "feasible" if f.feasible else "NOT feasible"
    print(f"{f.task} on {f.object} with {f.robot}: {verdict}", file=file)
    for line in (f"{f.robot}: " + _chain(c) for c in f.platform):
        print(f"  platform: {line}", file=file)
    width = max((len(a.name) for a in f.actions), default=0)
    for a in f.actions:
        if a.feasible:
            print(f"  {a.name:<{width}}  ok", file=file)
        else:
            print(f"  {a.name:<{width}}  missing:", file=file)
            for c in a.missing:
                print(f"      {_chain(c)}", file=file)


def _chain(chain) -> str:
    from knowledge.reasoner import render_chain

    return render_chain(chain)


@interruptible
def cmd_feasible(args) -> int:
    """The symbolic answer; with a scene (``--placement`` or ``--seed``) and one robot,
    a feasible answer is checked by the kinematic dry run in that scene (planner.dry_run)."""
    scene = getattr(args, "placement_given", False) or getattr(args, "seed", None) is not None
    reasoner = open_reasoner(args)
    _names(reasoner, args, allow_all=True)
    if args.robot == "all":
        rows = reasoner.matrix(args.task, obj=args.object, placement=args.placement, part=args.part)
        if args.json:
            _dump([f.to_json() for f in rows])
        else:
            obj = rows[0].object if rows else args.object
            print(f"{args.task} on {obj}:")
            width = max(len(f.robot) for f in rows)
            for f in rows:
                missing = [a.name for a in f.actions if not a.feasible] + (["platform"] if f.platform else [])
                status = "feasible" if f.feasible else "NOT feasible: " + ", ".join(missing)
                print(f"  {f.robot:<{width}}  {status}")
        # the matrix is an answer about the task: 0 if some robot can do it
        return EXIT_OK if any(f.feasible for f in rows) else EXIT_FAILED
    f = reasoner.feasibility(args.task, robot=args.robot, obj=args.object, placement=args.placement, part=args.part)
    dry = None
    if scene and f.feasible:
        from planner.plan import geometric_answer

        dry = geometric_answer(reasoner, args, f)
    seen = recorded_experience(args, f)
    if args.json:
        _dump(dict(f.to_json(), **({"dry_run": dry.to_json()} if dry is not None else {}),
                   experience=seen.to_json()))
    else:
        print_feasibility(f)
        for line in dry.lines() if dry is not None else ():
            print(f"  {line}")
        if seen.trials:
            print(f"  experience: {seen.sentence(f.feasible)}"
                  f" ({seen.campaigns} campaign{'s' if seen.campaigns != 1 else ''}, robohow bench)")
    return EXIT_OK if f.feasible and (dry is None or dry.ok) else EXIT_FAILED


@interruptible
def cmd_spec(args) -> int:
    from controller.language import ProgramError, program_from_data

    from ontology.kb import UnknownNameError

    reasoner = open_reasoner(args)
    _names(reasoner, args)
    f = reasoner.feasibility(args.task, robot=args.robot, obj=args.object, placement=args.placement, part=args.part)
    if args.action is not None:  # only that action has to be feasible
        known = [a.name for a in f.actions]
        if args.action not in known:
            raise CommandError(f"unknown action {args.action!r} of {args.task} (known: {', '.join(known)})")
        f = dataclasses.replace(f, actions=[a for a in f.actions if a.name == args.action],
                                feasible=not f.platform and all(a.feasible for a in f.actions if a.name == args.action))
    if not f.feasible:
        print_request_for_help(reasoner, f, placement=args.placement, part=args.part)
        return EXIT_FAILED
    try:
        data = reasoner.spec(args.task, robot=args.robot, obj=args.object, check=False, action=args.action,
                             placement=args.placement, part=args.part)
    except UnknownNameError as exc:
        raise CommandError(str(exc)) from None
    try:  # the emitted program must be a valid one: a failure here is a KB or rules bug
        program_from_data(data)
    except ProgramError as exc:
        raise RuntimeError(f"the knowledge base emitted an invalid program: {exc}") from None
    text = json.dumps(data, indent=2, ensure_ascii=False) + "\n"
    if args.out:
        try:
            Path(args.out).write_text(text)
        except OSError as exc:
            raise CommandError(f"cannot write {args.out}: {exc.strerror or exc}") from None
        print(f"wrote {args.out}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return EXIT_OK


# ------------------------------------------------------------------------------------------
# run: feasibility first, a request for help when it is not
# ------------------------------------------------------------------------------------------
def print_request_for_help(reasoner, f, *, file=None, override: bool = False, placement: str = "near",
                           part: Optional[str] = None) -> None:
    """What the robot cannot do, what would make it possible, and who could do it."""
    file = file or sys.stderr
    what = f"{f.task} on {f.object}" if f.object else f"the program {f.task!r}"
    print(f"robohow: I cannot do {what} with {f.robot}. Please help.", file=file)
    print("What I cannot do:", file=file)
    for line in f.explanations():
        print(f"  - {line}", file=file)
    print("What would make it possible:", file=file)
    for line in f.remedies():
        print(f"  - {line}", file=file)
    if f.object:
        able = [g.robot for g in reasoner.matrix(f.task, obj=f.object, placement=placement, part=part) if g.feasible]
        if able:
            simulated = simulated_robots(reasoner.kb)
            names = ", ".join(r + ("" if r in simulated else " (not simulated)") for r in able)
            print(f"  - or give the task to a robot that can: {names}", file=file)
    if override:
        print("(to run it in simulation all the same: --no-feasibility-check)", file=file)


def simulated_robots(kb) -> list[str]:
    """The KB robots the simulation runs: those with a platform model (URDF, base link)."""
    from sim.platform import simulated_platforms

    return simulated_platforms(kb)


def settable(kb, robot: str) -> Optional[str]:
    """``None`` when the simulation can set ``robot`` up as a run does (its model read from
    the knowledge base, loaded in a headless PyBullet world, its kinematics built), else why
    not."""
    from planner.runner import RunError, kinematics_of
    from sim.bullet_robot import BulletRobot
    from sim.platform import PlatformModel, PlatformModelError
    from sim.world import LoadError, World

    try:
        platform = PlatformModel.from_kb(kb, robot)
        with World(visual_shapes=False) as world:
            kinematics_of(platform, BulletRobot(world, platform))
    except (PlatformModelError, LoadError, RunError, ValueError) as exc:
        return str(exc)
    return None


def buildable(kb, obj: str) -> Optional[str]:
    """``None`` when the simulation can build ``obj`` from its model, else why not."""
    from sim.articulated import UnbuildableObjectError
    from sim.scene import object_model

    try:
        object_model(kb, obj)
    except UnbuildableObjectError as exc:
        return str(exc)
    return None
