"""The Prolog rules (``knowledge/robohow.pl``) over a loaded knowledge base, from Python.

:class:`Reasoner` loads the knowledge base's inferred graph (``ontology.kb``) into
SWI-Prolog's triple store through pyswip and asks the rules:

* :meth:`Reasoner.feasibility` - can a robot do a task on an object, action by action,
  and if not, why (:class:`Feasibility`, whose :meth:`~Feasibility.explanations` are the
  chains of the issue: ``roll: constraint press_down -> behaviour physical_interaction ->
  needs PhysicalInteractionControl -> needs ForceSensingAtTool -> pr2 has no
  ToolWrenchSensor``);
* :meth:`Reasoner.actions` - the ordered primitive actions of a task for an object;
* :meth:`Reasoner.spec` - the task-language program of the task bound to the object,
  for a robot that can do it (the dict :func:`controller.language.program_from_data`
  takes and ``robohow run --program`` reads as JSON).

SWI-Prolog has one engine per process; every :class:`Reasoner` shares it, and the triple
store holds the knowledge base that was opened last (opening the same one again is free).
"""
from __future__ import annotations

import json
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Optional

from rdflib import RDF

from ontology.kb import RH, KnowledgeBase, KnowledgeBaseError, UnknownNameError

__all__ = ["Reasoner", "Feasibility", "ActionVerdict", "PrologUnavailableError",
           "InfeasibleTaskError", "RULES_FILE", "render_chain", "merge_platform"]

RULES_FILE = Path(__file__).resolve().parent / "robohow.pl"
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class PrologUnavailableError(KnowledgeBaseError):
    """SWI-Prolog or pyswip is missing (``apt-get install swi-prolog-nox``; ``pip install pyswip``)."""


class InfeasibleTaskError(KnowledgeBaseError):
    """A spec was asked for a task the robot cannot do; ``feasibility`` says why."""

    def __init__(self, feasibility: "Feasibility"):
        self.feasibility = feasibility
        super().__init__(f"{feasibility.robot} cannot {feasibility.task} ({feasibility.object}): "
                         + "; ".join(feasibility.explanations()))


# ------------------------------------------------------------------------------------------
# answers
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ActionVerdict:
    """One primitive action: ``missing`` holds one explanation chain (a list of steps,
    dicts with a ``step`` key, see :func:`render_chain`) per missing need."""

    name: str
    feasible: bool
    missing: list = field(default_factory=list)


@dataclass(frozen=True)
class Feasibility:
    """Whether ``robot`` can do ``task`` on ``object``.

    ``platform`` holds the chains of what the platform itself lacks whatever it does
    (a legged robot without balance control); ``actions`` the verdict of each primitive
    action in order.
    """

    task: str
    object: str
    robot: str
    feasible: bool
    platform: list
    actions: list[ActionVerdict]

    @classmethod
    def from_json(cls, data: dict) -> "Feasibility":
        return cls(task=data.get("task", ""), object=data.get("object", ""), robot=data["robot"],
                   feasible=bool(data["feasible"]), platform=data["platform"],
                   actions=[ActionVerdict(a["name"], bool(a["feasible"]), a["missing"])
                            for a in data["actions"]])

    def to_json(self) -> dict:
        return {"task": self.task, "object": self.object, "robot": self.robot,
                "feasible": self.feasible, "platform": self.platform,
                "actions": [{"name": a.name, "feasible": a.feasible, "missing": a.missing,
                             "explanations": [render_chain(c) for c in a.missing]}
                            for a in self.actions],
                "explanations": self.explanations()}

    def explanations(self) -> list[str]:
        """One line per missing need: ``<action>: <chain>`` (``<robot>:`` for the platform)."""
        out = [f"{self.robot}: {render_chain(c)}" for c in self.platform]
        for a in self.actions:
            out.extend(f"{a.name}: {render_chain(c)}" for c in a.missing)
        return out

    def remedies(self) -> list[str]:
        """What would make the task possible: the distinct ends of the chains, as requests."""
        seen: list[str] = []
        for chain in self.platform + [c for a in self.actions for c in a.missing]:
            leaf = chain[-1]
            text = _remedy(leaf)
            if text not in seen:
                seen.append(text)
        return seen


_SHOWN_KINDS = {"constraint": "constraint", "monitor": "monitor", "behaviour": "behaviour",
                "expression_type": "expression", "variable": "variable",
                "external_variable": "value", "role": "frame", "platform": "platform"}


def render_chain(chain: list[dict]) -> str:
    """``constraint press_down -> behaviour physical_interaction -> needs
    PhysicalInteractionControl -> needs ForceSensingAtTool -> pr2 has no ToolWrenchSensor``.

    The path of used things keeps what a reader recognises in a program (constraints,
    monitors, behaviours, expression types, variables, robot frames; the primitive too
    when the chain ends at a missing object feature) and leaves out the plumbing
    (the action itself, templates, expression specs).
    """
    parts: list[str] = []
    ends_at_feature = bool(chain) and chain[-1]["step"] == "no_feature"
    for step in chain:
        kind = step["step"]
        if kind == "uses":
            label = _SHOWN_KINDS.get(step["kind"])
            if label is None and ends_at_feature and step["kind"] == "primitive":
                label = "primitive"
            if label is not None:
                parts.append(f"{label} {step['name']}")
        elif kind == "needs":
            parts.append(f"needs {step['capability']}")
        elif kind == "none_of":
            parts.append("has none of " + " or ".join(
                f"{b['capability']} ({'; '.join(render_chain(r) for r in b['reasons'])})"
                for b in step["branches"]))
        elif kind == "no_component":
            parts.append(f"{step['robot']} has no {step['component']}" + _gloss(step.get("comment")))
        elif kind == "framework_lacks":
            parts.append(f"its control framework {step['framework']} lacks {step['lacks']}")
        elif kind == "no_control_framework":
            parts.append(f"{step['robot']} has no control framework")
        elif kind == "no_feature":
            parts.append(f"{step['object']} has no feature playing {step['role']}" + _gloss(step.get("comment")))
        elif kind == "beyond_limit":
            parts.append(f"moves {step['joint']} by {step['travel']:g}, beyond its range of {step['range']:g}")
        elif kind == "wrong_joint_type":
            parts.append(f"{step['joint']} is a {_joint_kind(step['has'])}; this needs a {_joint_kind(step['needs'])}")
        elif kind == "no_moving_joint":
            parts.append(f"{step['link']} does not move (no joint but fixed ones to the root)")
        elif kind == "too_thick":
            parts.append(f"grasps {step['link']}, {step['thickness']:g} m thick: {step['robot']}'s gripper opens "
                         f"{step['opening']:g} m")
        elif kind == "no_work_surface":
            parts.append(f"{step['object']} rests on {step['support']}: {step['robot']} has no rh:workSurfaceRegion "
                         "(where its tool works on a table top, and so where it stands at one)")
        elif kind == "not_derived":
            parts.append(f"the reasoner did not derive {step['capability']} for {step['robot']}")
        else:  # a step kind added to the rules but not here
            parts.append(json.dumps(step))
    return " -> ".join(parts)


def _joint_kind(cls: str) -> str:
    return {"PrismaticJoint": "prismatic joint (a straight slide)", "RevoluteJoint": "revolute joint (a hinge)",
            "FixedJoint": "fixed joint"}.get(cls, cls)


def _gloss(comment: Optional[str]) -> str:
    if not comment:
        return ""
    text = comment.strip().rstrip(".")
    return f" ({text[0].lower() + text[1:]})" if text else ""


def _remedy(leaf: dict) -> str:
    kind = leaf["step"]
    if kind == "none_of":  # any one alternative, each needing all of its own remedies
        return " or ".join(" and ".join(_remedy(r[-1]) for r in b["reasons"]) for b in leaf["branches"])
    if kind == "no_component":
        return f"give {leaf['robot']} a {leaf['component']}" + _gloss(leaf.get("comment"))
    if kind == "framework_lacks":
        return f"a control framework that implements {leaf['lacks']} (not {leaf['framework']})"
    if kind == "no_control_framework":
        return f"a control framework for {leaf['robot']}"
    if kind == "beyond_limit":
        return (f"an object whose {leaf['joint']} moves at least {leaf['travel']:g} "
                f"(it moves {leaf['range']:g})")
    if kind == "wrong_joint_type":
        return f"an object whose part moves on a {_joint_kind(leaf['needs'])} (or another task for it)"
    if kind == "no_moving_joint":
        return f"an object whose {leaf['link']} moves"
    if kind == "too_thick":
        return (f"a handle thinner than {leaf['opening'] - 0.01:g} m, or a gripper that opens more than "
                f"{leaf['thickness'] + 0.01:g} m")
    if kind == "no_work_surface":
        return (f"give {leaf['robot']} a rh:workSurfaceRegion (where its tool works on {leaf['support']}'s top, "
                "in its base frame)")
    if kind == "no_feature":
        return (f"describe the {leaf['role']} feature of {leaf['object']}" + _gloss(leaf.get("comment"))
                + " in its model (robohow kb add)")
    return render_chain([leaf])


# ------------------------------------------------------------------------------------------
# the reasoner
# ------------------------------------------------------------------------------------------
class _Engine:
    """The process's one SWI-Prolog engine, with the rules consulted once."""

    prolog = None
    loaded: Optional[str] = None  # the key of the knowledge base in the triple store

    @classmethod
    def get(cls):
        if cls.prolog is None:
            try:
                from pyswip import Prolog
            except ImportError as exc:  # pyswip missing, or libswipl not found
                raise PrologUnavailableError(
                    f"SWI-Prolog is not usable from Python ({exc}); install it with "
                    "`apt-get install -y --no-install-recommends swi-prolog-nox` "
                    "(`make setup` does) and the Python package pyswip") from None
            prolog = Prolog()
            prolog.consult(str(RULES_FILE))
            cls.prolog = prolog
        return cls.prolog


def _atom(text: str) -> str:
    """A Prolog quoted atom."""
    return "'" + text.replace("\\", "\\\\").replace("'", "\\'") + "'"


class Reasoner:
    """The rules of ``knowledge/robohow.pl`` over ``kb`` (see the module docstring)."""

    def __init__(self, kb: KnowledgeBase):
        self.kb = kb
        self._robots = set(kb.robots())
        self._objects = set(kb.objects())
        self._tasks = set(kb.tasks())
        self._prolog = _Engine.get()
        self._key = str(kb.cache_file) if kb.cache_file is not None else f"graph-{id(kb.graph)}"
        self._ensure_loaded()

    @classmethod
    def load(cls, paths: Optional[Iterable] = None, **kwargs) -> "Reasoner":
        """:meth:`KnowledgeBase.load` (same arguments), then the rules over it."""
        return cls(KnowledgeBase.load(paths, **kwargs))

    def _ensure_loaded(self) -> None:
        if _Engine.loaded == self._key:
            return
        if self.kb.cache_file is not None and self.kb.cache_file.exists():
            self._query(f"robohow:load_kb({_atom(str(self.kb.cache_file))})")
        else:  # not cached (reason=False, or the cache was not writable): hand over Turtle
            with tempfile.TemporaryDirectory(prefix="robohow_kb_") as tmp:
                path = self.kb.export_turtle(Path(tmp) / "kb.ttl")
                self._query(f"robohow:load_kb({_atom(str(path))})")
        _Engine.loaded = self._key

    def _query(self, goal: str) -> list[dict]:
        try:
            return list(self._prolog.query(goal))
        except Exception as exc:  # pyswip raises PrologError for exceptions in the goal
            raise KnowledgeBaseError(f"the rules failed on {goal}: {exc}") from None

    def _json(self, goal: str) -> object:
        """Run ``goal`` whose last argument ``J`` is a JSON string, and decode it."""
        self._ensure_loaded()
        rows = self._query(goal)
        if not rows:
            raise KnowledgeBaseError(f"the rules found no answer for {goal}")
        value = rows[0]["J"]
        return json.loads(value.decode() if isinstance(value, bytes) else str(value))

    # ----------------------------------------------------------------- names
    def _check(self, name: str, known: set, what: str) -> str:
        if not isinstance(name, str) or not _NAME.match(name) or name not in known:
            raise UnknownNameError(f"unknown {what} {name!r} (known: {', '.join(sorted(known))})")
        return name

    def check_names(self, *, task: Optional[str] = None, obj: Optional[str] = None,
                    robot: Optional[str] = None) -> None:
        """Raise :class:`UnknownNameError` (listing the known names) for a name the
        knowledge base does not have."""
        if task is not None:
            self._check(task, self._tasks, "task")
        if obj is not None:
            self._check(obj, self._objects, "object")
        if robot is not None:
            self._check(robot, self._robots, "robot")

    def _task_object(self, task: str, obj: Optional[str]) -> tuple[str, str]:
        self._check(task, self._tasks, "task")
        if obj is not None:
            self._check(obj, self._objects, "object")
        return task, obj or ""

    def default_object(self, task: str) -> str:
        self._check(task, self._tasks, "task")
        rows = self.kb.sparql("SELECT ?o WHERE { ?t rh:defaultObject ?o }", t=task)
        if not rows:
            raise UnknownNameError(f"{task} has no object of its own: name one with --object "
                                   f"(known: {', '.join(sorted(self._objects))})")
        return self.kb.name(rows[0][0])

    # ----------------------------------------------------------------- questions
    def feasibility(self, task: str, *, robot: str, obj: Optional[str] = None,
                    placement: str = "near", part: Optional[str] = None) -> Feasibility:
        """Can ``robot`` do ``task`` on ``obj`` (default: the task's default object) placed
        ``near`` (in its reach) or ``far`` (it must go there first), acting on its ``part``
        (default: the object's rh:defaultPart, a chest's target drawer)?"""
        task, obj = self._task_object(task, obj)
        self._check(robot, self._robots, "robot")
        options = self._options(obj or self.default_object(task), placement, part)
        data = self._json(f"robohow:feasibility_json({_atom(task)}, {_atom(obj)}, {_atom(robot)}, {options}, J)")
        return Feasibility.from_json(data)

    def matrix(self, task: str, *, obj: Optional[str] = None, placement: str = "near",
               part: Optional[str] = None) -> list[Feasibility]:
        """:meth:`feasibility` for every robot of the knowledge base, by name."""
        task, obj = self._task_object(task, obj)
        options = self._options(obj or self.default_object(task), placement, part)
        data = self._json(f"robohow:matrix_json({_atom(task)}, {_atom(obj)}, {options}, J)")
        return [Feasibility.from_json(d) for d in data]

    def actions(self, task: str, *, obj: Optional[str] = None, placement: str = "near",
                part: Optional[str] = None, robot: Optional[str] = None) -> dict:
        """The ordered primitive actions of ``task`` for ``obj``: for each, its name, the
        KB action, the capabilities and roles it requires and the object features bound.
        With ``robot``, the actions as that robot does them (the variants of its
        capabilities: a legged platform walks where a wheeled one drives)."""
        task, obj = self._task_object(task, obj)
        if robot is not None:
            self._check(robot, self._robots, "robot")
        options = self._options(obj or self.default_object(task), placement, part, robot)
        return self._json(f"robohow:actions_json({_atom(task)}, {_atom(obj)}, {options}, J)")

    def parts(self, obj: str) -> list[str]:
        """The parts of ``obj`` that own features (rh:ofPart): what ``part`` may name."""
        self._check(obj, self._objects, "object")
        rows = self.kb.sparql("SELECT DISTINCT ?p WHERE { ?o rh:hasFeature ?f . ?f rh:ofPart ?p }", o=obj)
        return sorted(self.kb.name(r[0]) for r in rows)

    def _options(self, obj: str, placement: str, part: Optional[str], robot: Optional[str] = None) -> str:
        """The rules' options list: ``[placement(P), part(X), robot(R)]``."""
        placement = self._placement(placement)
        items = [f"placement({_atom(placement)})"]
        if robot is not None:
            items.append(f"robot({_atom(robot)})")
        if part is not None:
            known = self.parts(obj)
            if part not in known:
                raise UnknownNameError(f"{obj} has no part {part!r} with features of its own "
                                       f"(its parts: {', '.join(known) or 'none: it has one'})")
            items.append(f"part({_atom(part)})")
        return "[" + ", ".join(items) + "]"

    def placements(self) -> list[str]:
        """The placements the knowledge base knows (near, far)."""
        return sorted(self.kb.name(s) for s in self.kb.graph.subjects(RDF.type, RH.Placement))

    def _placement(self, placement: str) -> str:
        return self._check(placement, set(self.placements()), "placement")

    def spec(self, task: str, *, robot: str, obj: Optional[str] = None, check: bool = True,
             action: Optional[str] = None, placement: str = "near", part: Optional[str] = None) -> dict:
        """The program of ``task`` bound to ``obj`` for ``robot``; with ``action`` (one of
        :meth:`actions`' names), the program of that action alone (one state).

        Raises :class:`InfeasibleTaskError` when the robot cannot do the task (unless
        ``check`` is false).  The task's templates use the generic ``robot/...`` frames every
        platform defines; the robot enters through its own safety constraints, added to
        every task (:meth:`with_platform`).
        """
        if check:
            verdict = self.feasibility(task, robot=robot, obj=obj, placement=placement, part=part)
            if not verdict.feasible:
                raise InfeasibleTaskError(verdict)
        else:
            self._check(robot, self._robots, "robot")
        task, obj = self._task_object(task, obj)
        options = self._options(obj or self.default_object(task), placement, part, robot)
        if action is not None:
            names = [a["name"] for a in self.actions(task, obj=obj or None, placement=placement, part=part,
                                                     robot=robot)["actions"]]
            self._check(action, set(names), f"action of {task}")
        program = self._json(f"robohow:spec_json({_atom(task)}, {_atom(obj)}, {_atom(action or '')}, "
                             f"{options}, J)")
        return self.with_platform(program, robot=robot)

    def platform_fragment(self, robot: str) -> dict:
        """The platform's own safety constraints (rh:hasSafetyTemplate of the platform and its
        components) as a program fragment: primitives, expressions, constraints, ``levels``
        (constraint names by level), monitors and ``failure_events``."""
        self._check(robot, self._robots, "robot")
        return self._json(f"robohow:platform_spec_json({_atom(robot)}, J)")

    def with_platform(self, program: dict, *, robot: str) -> dict:
        """``program`` (a program's data) with the platform's safety constraints in every task
        (at their levels) and its monitors in every task, their events going to the program's
        first failure state in every state: a hand-written program cannot switch a robot's
        balance off.  Raises :class:`KnowledgeBaseError` when a name of the fragment is taken
        in the program by something else."""
        return merge_platform(program, self.platform_fragment(robot))

    def program_feasibility(self, program, *, robot: str) -> Feasibility:
        """What a hand-written program (a :class:`controller.language.Program`) needs of
        ``robot``, from the task-language names it uses (behaviours, expression types,
        monitored variables, external values, robot frames)."""
        self._check(robot, self._robots, "robot")
        names = sorted(_language_names(program))
        listing = "[" + ", ".join(_atom(n) for n in names) + "]"
        data = self._json(f"robohow:program_feasibility_json({_atom(robot)}, {listing}, J)")
        return Feasibility.from_json({**data, "task": program.name, "object": ""})


def _same_entry(section: str, a, b) -> bool:
    """Whether two entries of a program section say the same in the task language: a
    program read from a file and dumped again writes vectors as {x, y, z}, the emitter as
    lists."""
    from pydantic import TypeAdapter, ValidationError

    from controller.language import Program

    adapter = TypeAdapter(Program.model_fields[section].annotation)
    try:
        return adapter.dump_python(adapter.validate_python({"_": a}), mode="json") == \
            adapter.dump_python(adapter.validate_python({"_": b}), mode="json")
    except ValidationError:
        return False


def merge_platform(program: dict, fragment: dict) -> dict:
    """See :meth:`Reasoner.with_platform` (merging twice gives the same program).

    A legged platform's balance depends on what it stands on: ``fragment["supports"]``
    holds, by support phase (``double``, ``left``, ``right``), the templates of that phase
    (which soles are held, the support polygon the centre of mass stays in).  Each task
    gets the common part and the part of its own ``support`` (default ``double``); a task
    that names a phase the platform does not have is refused."""
    out = json.loads(json.dumps(program))  # a deep copy
    clashes: list[str] = []
    robot = fragment.get("robot", "the platform")

    def add_entries(part: dict) -> None:
        for key in ("primitives", "expressions", "constraints", "monitors"):
            section = out.setdefault(key, {})
            for name, value in part.get(key, {}).items():
                if name in section and section[name] != value and f"{key}.{name}" not in clashes \
                        and not _same_entry(key, section[name], value):
                    clashes.append(f"{key}.{name}")
                section[name] = value

    def add_levels(task: dict, part: dict) -> None:
        for level, names in part.get("levels", {}).items():
            if names:
                current = task.setdefault(level, [])
                current.extend(n for n in names if n not in current)
        mons = task.setdefault("monitors", [])
        mons.extend(m for m in part.get("task_monitors", []) if m not in mons)  # a composite's members are not raised

    supports = fragment.get("supports") or {}
    used = set()
    for name, task in out.get("tasks", {}).items():
        phase = task.get("support", "double")
        if supports and phase not in supports:
            raise KnowledgeBaseError(f"task {name} stands on support {phase!r}, which {robot} has no balance "
                                     f"template for (its supports: {', '.join(sorted(supports))})")
        if not supports and phase != "double":
            raise KnowledgeBaseError(f"task {name} stands on support {phase!r}, but {robot} has no support phases "
                                     f"(it does not stand on soles)")
    add_entries(fragment)
    for task in out.get("tasks", {}).values():
        phase = task.get("support", "double")
        if phase in supports and phase not in used:
            add_entries(supports[phase])
            used.add(phase)
    if clashes:
        raise KnowledgeBaseError(f"the program already uses {', '.join(clashes)} for something else than "
                                 f"{robot}'s safety constraints")
    for task in out.get("tasks", {}).values():
        add_levels(task, fragment)
        if task.get("support", "double") in supports:
            add_levels(task, supports[task.get("support", "double")])
    failure_events = list(fragment.get("failure_events", []))
    for part in supports.values():
        failure_events.extend(e for e in part.get("failure_events", []) if e not in failure_events)
    failures = out.get("failure") or ["failure"]
    rerouted = []
    for name, state in out.get("states", {}).items():
        transitions = state.setdefault("transitions", {})
        for event in failure_events:
            if transitions.get(event, failures[0]) not in failures:  # a program cannot switch safety off
                rerouted.append(f"{name}: {event} -> {transitions[event]}")
            transitions.setdefault(event, failures[0])
    if rerouted:
        raise KnowledgeBaseError(f"the program sends {robot}'s safety events "
                                 f"elsewhere than to failure ({'; '.join(rerouted)})")
    return out


def _language_names(program) -> set[str]:
    names: set[str] = set()
    for expr in program.expressions.values():
        names.add(expr.type)
    for c in program.constraints.values():
        names.add(c.behaviour)
    for m in program.monitors.values():
        if m.type not in ("all", "any"):  # a composite reads its members, which are here too
            names.add(m.variable)
    for prim in program.primitives.values():
        frame = prim.object_frame
        if frame.startswith("robot/"):
            names.add(frame)
    return names
