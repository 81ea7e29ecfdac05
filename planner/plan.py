"""From a goal on the command line to what a run needs: :class:`RunPlan`.

``robohow run TASK --robot R [--object O] [--program FILE]`` asks the knowledge base first
(feasibility; a request for help when the robot cannot), takes the program it emits (or the
file, with the platform's own safety constraints added), and reads the simulation models
of the robot and of the task's objects from the knowledge base, with the task's goal as the
world will judge it.  :func:`resolve_run` returns the plan, or the exit code to stop with.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import Optional


from planner.console import EXIT_BAD_INPUT, EXIT_FAILED, CommandError
from planner.console import err as _note
from planner.console import report_program_errors

__all__ = ["RunPlan", "WorldGoal", "GoalCondition", "GeometricAnswer", "resolve_run", "kb_plan", "dry_run_of", "geometric_answer", "NO_DRY_RUN_IN_A_ROOM", "no_dry_run",
           "world_goal", "OBJECT_SIDE"]

#: ends of explanation chains about the object (what the physics will need of it): no
#: override runs those, since no program can bind a missing feature or open a drawer
#: further than it goes
OBJECT_SIDE = ("no_feature", "beyond_limit", "wrong_joint_type", "no_moving_joint", "too_thick")


@dataclass(frozen=True)
class GoalCondition:
    """One condition of a task's goal as the simulated world measures it: ``value`` (a
    published name, ``chest/drawer_joint``) at least ``lower`` (and at most ``upper``)."""

    value: str
    lower: Optional[float] = None
    upper: Optional[float] = None
    text: str = ""

    def met(self, values: dict) -> Optional[bool]:
        v = values.get(self.value)
        if v is None:
            return None
        return (self.lower is None or v >= self.lower) and (self.upper is None or v <= self.upper)


@dataclass(frozen=True)
class WorldGoal:
    """A task's goal in the world: every one of its conditions holds."""

    conditions: tuple

    @property
    def text(self) -> str:
        return " and ".join(c.text for c in self.conditions)

    def met(self, values: dict) -> Optional[bool]:
        """True when every condition holds, None when one is not measured."""
        verdicts = [c.met(values) for c in self.conditions]
        return None if any(v is None for v in verdicts) else all(verdicts)

    def to_json(self, values: dict) -> dict:
        """summary.json's ``world``: the goal, what was measured, met; a goal of several
        conditions lists each under ``conditions``."""
        out = {"goal": self.text, "met": self.met(values)}
        if len(self.conditions) == 1:
            out["value"] = values.get(self.conditions[0].value)
        else:
            out["value"] = None
            out["conditions"] = [{"goal": c.text, "value": values.get(c.value), "met": c.met(values)}
                                 for c in self.conditions]
        return out


@dataclass
class RunPlan:
    task: str
    object: str
    program: object  # controller.language.Program
    program_source: str  # "knowledge base" or the file
    program_data: Optional[dict]  # what program.json holds
    feasibility: dict
    platform: object  # sim.platform.PlatformModel
    models: list  # the task's objects' simulation models, its own first
    kinds: list
    anchor_role: str = "HandlePoint"
    part: Optional[str] = None  # the link of the part acted on (None: the object's default)
    goal: Optional[WorldGoal] = None
    notes: list = field(default_factory=list)
    room: object = None  # sim.scene.RoomSetting of an in_room placement
    sources: list = field(default_factory=list)  # factories f(scene, truth) -> Source (perception)


def world_goal(kb, task: str, model, part: Optional[str] = None) -> Optional[WorldGoal]:
    """The task's rh:hasGoal for the object ``model``, every one of them: the joint that
    moves the feature playing its rh:goalRole (or a published value rh:goalValue) at least
    rh:lower; None when the task has none the object can be judged by."""
    from ontology.kb import RH

    g = kb.graph
    conditions = []
    for goal in sorted(g.objects(RH[task], RH.hasGoal), key=str):
        def num(prop):
            v = g.value(goal, RH[prop])
            return None if v is None else float(v.toPython())

        lower, upper = num("lower"), num("upper")
        value = g.value(goal, RH.goalValue)
        if value is not None:
            name = str(value).replace("{object}", model.scene_name)
        else:
            role = g.value(goal, RH.goalRole)
            feature = model.feature(kb.name(role), part) if role is not None else None
            joint = model.moving_joint(feature.link) if feature is not None else None
            if joint is None:
                continue
            name = f"{model.scene_name}/{joint.name}"
        bounds = " and ".join(x for x in (f">= {lower:g}" if lower is not None else "",
                                          f"<= {upper:g}" if upper is not None else "") if x)
        conditions.append(GoalCondition(name, lower, upper, f"{name} {bounds}"))
    return WorldGoal(tuple(conditions)) if conditions else None


def resolve_run(args, reasoner) -> RunPlan | int:
    """The plan of ``robohow run`` (planner.cli.cmd_run), or the exit code to stop with (the
    message is printed)."""
    from controller.language import ProgramError, load_program
    from planner.kb_cli import _names, print_request_for_help

    task = "open_drawer" if args.task == "drawer" else args.task  # the scenario's old name
    args.task = task
    _names(reasoner, args)
    obj = args.object or reasoner.default_object(task)
    program_source = "knowledge base"
    if args.program:
        try:
            program = load_program(args.program)
        except ProgramError as exc:
            report_program_errors(exc, args.program)
            return EXIT_BAD_INPUT
        f = reasoner.program_feasibility(program, robot=args.robot)
        program_source = str(args.program)
    else:
        f = reasoner.feasibility(task, robot=args.robot, obj=obj, placement=args.placement, part=args.part)
        program = None
    object_side = [c for a in f.actions for c in a.missing if c[-1]["step"] in OBJECT_SIDE]
    if not f.feasible and object_side:
        # the override is for what the robot lacks; no program binds a feature the object
        # lacks, and none opens a drawer further than it goes
        print_request_for_help(reasoner, f, placement=args.placement, part=args.part)
        return EXIT_FAILED
    if not f.feasible:
        if args.no_feasibility_check:
            _note(f"the knowledge base says {args.robot} cannot do this; running anyway (--no-feasibility-check):")
            for line in f.explanations():
                print(f"  - {line}", file=sys.stderr)
        else:
            print_request_for_help(reasoner, f, override=True, placement=args.placement, part=args.part)
            return EXIT_FAILED
    elif not args.quiet:
        what = f"{task} on {obj}" if not args.program else f"the program {program.name!r}"
        _note(f"the knowledge base says {args.robot} can do {what}")
    return kb_plan(reasoner, task, obj=obj, robot=args.robot, placement=args.placement, part=args.part, feasibility=f,
                   program=program, program_source=program_source)


def kb_plan(reasoner, task: str, *, obj: str, robot: str, placement: str, part: Optional[str], feasibility,
            program=None, program_source: str = "knowledge base") -> RunPlan:
    """The plan of ``task`` on ``obj`` with ``robot`` from the knowledge base, whose
    ``feasibility`` the caller has asked: the program it emits (or ``program``, with the
    platform's safety constraints), the simulation models and the world's goal.
    CommandError when the robot or the object has no simulation model."""
    from controller.language import ProgramError, program_from_data
    from ontology.kb import KnowledgeBaseError
    from sim.articulated import UnbuildableObjectError
    from sim.platform import PlatformModel, PlatformModelError
    from planner.source_kinds import perception_sources
    from sim.scene import kind_for

    kb = reasoner.kb
    try:
        platform = PlatformModel.from_kb(kb, robot)
    except PlatformModelError as exc:
        raise CommandError(f"cannot run: {exc}") from None
    try:
        kind = kind_for(kb, obj)
        model = kind.model_from_kb(kb, obj)
    except UnbuildableObjectError as exc:
        raise CommandError(f"cannot simulate {obj}: {exc}") from None
    models, kinds = [model], [kind]
    for other in used_objects(kb, task):  # the task's tools and supports (rh:usesObject)
        try:
            other_kind = kind_for(kb, other)
            models.append(other_kind.model_from_kb(kb, other))
            kinds.append(other_kind)
        except UnbuildableObjectError as exc:
            raise CommandError(f"cannot simulate {other}, which {task} uses: {exc}") from None
    try:
        if program is None:  # the emitted program has the platform's safety constraints
            data = reasoner.spec(task, robot=robot, obj=obj, check=False, placement=placement, part=part)
        else:  # a hand-written program runs with them too
            data = reasoner.with_platform(program.model_dump(mode="json", exclude_unset=True), robot=robot)
        program = program_from_data(data)
    except (ProgramError, KnowledgeBaseError) as exc:
        raise CommandError(f"{robot}'s safety constraints do not fit the program: {exc}") from None
    platform = platform.for_frames(program.frames())  # a second arm only where the program uses it
    room = room_setting(kb, task, platform) if placement == "in_room" else None
    sources = perception_sources(kb, program, platform, model, obj)  # planner.source_kinds
    link = _part_link(kb, part)
    # the world judges the task's goal; a hand-written program is judged by it when it is
    # that task (its name), not when it does something else in the task's scene
    judged = program_source == "knowledge base" or program.name == task
    notes = [] if judged else [f"the program {program.name!r} is not {task}: the world does not judge {task}'s goal"]
    return RunPlan(task=task, object=obj, program=program, program_source=program_source, program_data=data,
                   feasibility=feasibility.to_json(), platform=platform, models=models, kinds=kinds,
                   anchor_role=_placement_role(kb, task), part=link,
                   goal=world_goal(kb, task, model, link) if judged else None, notes=notes, room=room,
                   sources=sources)


def used_objects(kb, task: str) -> list[str]:
    """The objects ``task`` uses besides the one it acts on (rh:usesObject), by name."""
    from ontology.kb import RH

    return sorted(kb.name(o) for o in kb.graph.objects(RH[task], RH.usesObject))


def room_setting(kb, task: str, platform):
    """The room of ``task`` (rh:takesPlaceIn) with its furnishings' models, for an in_room
    placement; CommandError when the task has none or the room cannot be built."""
    import math

    from ontology.kb import RH
    from sim.articulated import UnbuildableObjectError
    from sim.room import RoomModel
    from sim.scene import RoomSetting, kind_for

    room = kb.graph.value(RH[task], RH.takesPlaceIn)
    if room is None:
        raise CommandError(f"{task} takes place in no room (rh:takesPlaceIn): the in_room placement needs one")
    try:
        model = RoomModel.from_kb(kb, kb.name(room))
        furnishings = {}
        for name in model.furnishings:
            kind = kind_for(kb, name)
            furnishings[name] = (kind.model_from_kb(kb, name), kind)
    except UnbuildableObjectError as exc:
        raise CommandError(f"cannot build {task}'s room: {exc}") from None
    hfov = platform.camera.hfov if platform.camera is not None else math.radians(75.0)
    return RoomSetting(model, furnishings, hfov)


#: why an in_room placement has no kinematic dry run
NO_DRY_RUN_IN_A_ROOM = "no dry run in a room: the robot must find the object before its geometry can be checked"


def no_dry_run(plan: RunPlan, placement: str) -> str:
    """Why the plan's scene has no kinematic dry run ('' when it has one): a room (the
    robot must find the object first), or an object kind that says so (``no_dry_run``:
    a dough, whose shape and rolling force only the physics and the camera give)."""
    if placement == "in_room":
        return NO_DRY_RUN_IN_A_ROOM
    return getattr(plan.kinds[0], "no_dry_run", "") if plan.kinds else ""


def dry_run_of(plan: RunPlan, *, seed: int, placement: str, solver: str = "daqp"):
    """The kinematic dry run (:mod:`planner.dry_run`) of ``plan`` in the scene its run
    would build (``seed``, ``placement``, the plan's part); RunError where the run would
    fail to start."""
    from planner.dry_run import dry_run

    return dry_run(plan.program, plan.platform, plan.models, kinds=plan.kinds, anchor_role=plan.anchor_role,
                   part=plan.part, seed=seed, placement=placement, solver=solver)


def _part_link(kb, part: Optional[str]) -> Optional[str]:
    """The link name of the KB part ``part`` (the reasoner has checked it belongs to the object)."""
    from ontology.kb import RH

    return None if part is None else str(kb.graph.value(RH[part], RH.linkName))


def _placement_role(kb, task: str) -> str:
    from ontology.kb import RH

    role = kb.graph.value(RH[task], RH.placementRole)
    return kb.name(role) if role is not None else "HandlePoint"


@dataclass(frozen=True)
class GeometricAnswer:
    """What ``robohow feasible`` adds for a scene: the dry run's verdict (``dry_run``), or
    why there is none (``skipped``: the robot or the object has no simulation model; the
    symbolic answer stands), or why the scene itself rules the task out (``error``: the
    object cannot be placed where the robot acts on it, the program cannot run there)."""

    seed: int
    placement: str
    dry_run: object = None  # planner.dry_run.DryRun
    skipped: str = ""
    error: str = ""

    @property
    def ok(self) -> bool:
        return not self.error and (self.dry_run is None or self.dry_run.ok)

    def lines(self) -> list[str]:
        where = f"dry run (seed {self.seed}, {self.placement})"
        if self.skipped:
            return [f"{where}: none: {self.skipped}"]
        if self.error:
            return [f"{where}: NOT feasible in this scene: {self.error}"]
        d = self.dry_run
        head = [f"{where}: " + d.summary().removeprefix("dry run: ")]
        return head + ([f"  {line}" for line in d.reasons()] if not d.ok else [])

    def to_json(self) -> dict:
        out = {"seed": self.seed, "placement": self.placement, "ok": self.ok}
        if self.skipped:
            out["skipped"] = self.skipped
        if self.error:
            out["error"] = self.error
        if self.dry_run is not None:
            out.update(self.dry_run.to_json(), ok=self.ok)
        return out


def geometric_answer(reasoner, args, feasibility) -> GeometricAnswer:
    """The dry run of ``args.task`` (``robohow feasible``, one robot) in the scene of
    ``args.seed`` (default 0) and ``args.placement``, after a feasible ``feasibility``."""
    from planner.runner import RunError

    seed = 0 if args.seed is None else args.seed
    obj = args.object or reasoner.default_object(args.task)
    if args.placement == "in_room":
        return GeometricAnswer(seed, args.placement, skipped=NO_DRY_RUN_IN_A_ROOM)
    try:
        plan = kb_plan(reasoner, args.task, obj=obj, robot=args.robot, placement=args.placement, part=args.part,
                       feasibility=feasibility)
    except CommandError as exc:
        return GeometricAnswer(seed, args.placement, skipped=str(exc))
    skipped = no_dry_run(plan, args.placement)
    if skipped:
        return GeometricAnswer(seed, args.placement, skipped=skipped)
    try:
        return GeometricAnswer(seed, args.placement, dry_run=dry_run_of(plan, seed=seed, placement=args.placement))
    except RunError as exc:
        return GeometricAnswer(seed, args.placement, error=str(exc))
