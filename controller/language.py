"""The robohow task language: typed objects, validation and the published JSON Schema.

The language is the one of the seed paper (§3-6), written as JSON (or YAML for hand-written
programs).  A *program* is a state machine whose states each run a *task*; a task is a set
of *constraints* at three priorities (safety ≻ primary ≻ auxiliary) plus *monitors*; a
constraint applies a *behaviour* (Table 4) along the output space of an *expression*; a
geometric expression (Table 3) relates two *primitives*; a primitive is a geometric
*entity* (point, versor, line, plane; Table 2) in an *object frame*.

Object frames are named: ``world``; ``robot/<frame>`` (a URDF link, or a generic alias such
as ``robot/tool`` that each robot description maps to its own TCP, so that one program runs
on several robots); ``<object>/<link>`` for a link of an object in the scene.

Every error carries the path of the offending field, e.g.
``states.S1.timeout: field required``.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from controller.documents import DocumentError, read_document
from controller.geometry import EXPRESSIONS

#: the base variables a joint expression may name, per base kind: velocities in the base
#: frame (pinocchio's convention for its planar and free-flyer root joints)
BASE_DOFS = {"fixed": (), "planar": ("base_x", "base_y", "base_yaw"),
             "floating": ("base_x", "base_y", "base_z", "base_roll", "base_pitch", "base_yaw")}

LANGUAGE_VERSION = 1
VERSOR_TOLERANCE = 1e-6  # |‖n‖ - 1| allowed for a versor


class ProgramError(ValueError):
    """A program failed validation.  ``errors`` is a list of ``(path, message)``."""

    def __init__(self, errors: list[tuple[str, str]]):
        self.errors = errors
        super().__init__("\n".join(f"{path}: {msg}" if path else msg for path, msg in errors))


class _Strict(BaseModel):
    # strict: "0.0" or true is not a number (the published schema agrees); no NaN/inf
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


# --- entities (Table 2) -------------------------------------------------------------------

class Vector3(_Strict):
    """Three coordinates [m] in the primitive's object frame; ``[x, y, z]`` is accepted too."""

    x: float
    y: float
    z: float

    @model_validator(mode="before")
    @classmethod
    def _from_list(cls, data: Any) -> Any:
        if isinstance(data, (list, tuple)):
            if len(data) != 3:
                raise ValueError(f"expected 3 coordinates, got {len(data)}")
            return {"x": data[0], "y": data[1], "z": data[2]}
        return data

    @model_validator(mode="after")
    def _finite(self) -> "Vector3":
        if not all(math.isfinite(c) for c in (self.x, self.y, self.z)):
            raise ValueError("coordinates must be finite")
        return self

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.z)


class UnitVector3(Vector3):
    """A versor: three coordinates of unit norm (the paper's versor_unitary_mod_check)."""

    @model_validator(mode="after")
    def _unit(self) -> "UnitVector3":
        norm = math.hypot(self.x, self.y, self.z)
        if abs(norm - 1.0) > VERSOR_TOLERANCE:
            raise ValueError(f"a versor must have unit norm, this one has norm {norm:.6g}")
        return self


class PointEntity(_Strict):
    type: Literal["point"]
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0

    @model_validator(mode="after")
    def _finite(self) -> "PointEntity":
        Vector3(x=self.x, y=self.y, z=self.z)
        return self

    def coords(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.z)


class VersorEntity(_Strict):
    type: Literal["versor"]
    x: float
    y: float
    z: float

    @model_validator(mode="after")
    def _unit(self) -> "VersorEntity":
        UnitVector3(x=self.x, y=self.y, z=self.z)
        return self

    def coords(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.z)


class LineEntity(_Strict):
    type: Literal["line"]
    origin: Vector3 = Vector3(x=0, y=0, z=0)
    direction: UnitVector3


class PlaneEntity(_Strict):
    type: Literal["plane"]
    origin: Vector3 = Vector3(x=0, y=0, z=0)
    normal: UnitVector3


Entity = Annotated[Union[PointEntity, VersorEntity, LineEntity, PlaneEntity],
                   Field(discriminator="type")]


class Primitive(_Strict):
    """An entity grounded on an object frame (Table 2)."""

    entity: Entity
    object_frame: str = Field(min_length=1)

    @field_validator("object_frame")
    @classmethod
    def _frame_name(cls, name: str) -> str:
        if name == "world":
            return name
        head, sep, tail = name.partition("/")
        if not sep or not head or not tail:
            raise ValueError(f"object frame {name!r} is not 'world', 'robot/<frame>' or '<object>/<link>'")
        return name


# --- expressions (Table 3 and §3.3) -------------------------------------------------------

PrimitiveRef = Union[str, Primitive]
GEOMETRIC_EXPRESSION_TYPES = tuple(sorted(EXPRESSIONS))


class GeometricExpression(_Strict):
    """A scalar function of two primitives; ``type`` is a Table-3 expression name."""

    type: Literal[GEOMETRIC_EXPRESSION_TYPES]  # type: ignore[valid-type]
    p1: PrimitiveRef
    p2: PrimitiveRef


class JointExpression(_Strict):
    """The selection function y = q_i of one joint, by URDF name.

    ``joint: "*"`` stands for every controlled joint of the robot that runs the program
    (one constraint per joint): that is how robot-independent joint limits and posture
    centring are written.
    """

    type: Literal["joint"]
    joint: str = Field(min_length=1)


Expression = Annotated[Union[GeometricExpression, JointExpression], Field(discriminator="type")]


# --- trajectory generators and behaviours (Table 4) --------------------------------------

class TrapezoidalTrajectory(_Strict):
    """Trapezoidal velocity profile from the value at task start to the target."""

    type: Literal["trapezoidal"]
    max_velocity: float = Field(gt=0)  # [unit/s]
    max_acceleration: float = Field(gt=0)  # [unit/s²]


JointKeyword = Literal["centre", "limit"]
Target = Union[float, JointKeyword]


class _ConstraintBase(_Strict):
    expression: str = Field(min_length=1)
    weight: float = Field(default=1.0, gt=0)


class Positioning(_ConstraintBase):
    """Position regulation: ẏ = ẏ_d + K (y_d − y).  specification: dominant pole K [1/s].

    ``target``: a value, ``"current"`` (hold the value the expression has when the task
    starts) or, on joint expressions, ``"centre"`` (the middle of the joint range).
    """

    behaviour: Literal["positioning"]
    target: Union[float, Literal["centre", "current"]]
    trajectory: TrapezoidalTrajectory | None = None
    specification: float | None = Field(default=None, gt=0)


class MoveToward(_ConstraintBase):
    """Velocity regulation toward ``velocity`` [unit/s], first-order with pole K [1/s]."""

    behaviour: Literal["move_toward"]
    velocity: float
    specification: float | None = Field(default=None, gt=0)


class PhysicalInteraction(_ConstraintBase):
    """Force regulation to ``force`` [N or Nm] along the expression, pole K [1/s]."""

    behaviour: Literal["physical_interaction"]
    force: float
    trajectory: TrapezoidalTrajectory | None = None
    specification: float | None = Field(default=None, gt=0)


class CompliantPositioning(_ConstraintBase):
    """Position regulation that yields to force: rest position y_d + λ / k.

    specification: apparent stiffness k [N/m] or [Nm/rad].
    """

    behaviour: Literal["compliant_positioning"]
    target: Union[float, Literal["centre", "current"]]
    trajectory: TrapezoidalTrajectory | None = None
    specification: float | None = Field(default=None, gt=0)


class _Bounds(_ConstraintBase):
    lower: Union[float, Literal["limit"], None] = None
    upper: Union[float, Literal["limit"], None] = None

    @model_validator(mode="after")
    def _bounds(self):
        if self.lower is None and self.upper is None:
            raise ValueError("a limit needs 'lower', 'upper' or both")
        if isinstance(self.lower, float) and isinstance(self.upper, float) and self.lower > self.upper:
            raise ValueError(f"lower ({self.lower}) is above upper ({self.upper})")
        return self


class PositionLimit(_Bounds):
    """Inequality lower ≤ y ≤ upper, approached no faster than pole K [1/s] allows."""

    behaviour: Literal["position_limit"]
    specification: float | None = Field(default=None, gt=0)


class VelocityLimit(_Bounds):
    """Inequality lower ≤ ẏ ≤ upper [unit/s]."""

    behaviour: Literal["velocity_limit"]


class ForceLimit(_Bounds):
    """Inequality lower ≤ λ ≤ upper [N or Nm] on the force along the expression."""

    behaviour: Literal["force_limit"]
    specification: float | None = Field(default=None, gt=0)


Constraint = Annotated[
    Union[Positioning, MoveToward, PhysicalInteraction, CompliantPositioning,
          PositionLimit, VelocityLimit, ForceLimit],
    Field(discriminator="behaviour"),
]
BEHAVIOURS = ("positioning", "move_toward", "physical_interaction", "compliant_positioning",
              "position_limit", "velocity_limit", "force_limit")
FORCE_BEHAVIOURS = ("physical_interaction", "compliant_positioning", "force_limit")


# --- monitors (§6.2) ------------------------------------------------------------------------

Comparison = Literal["EQUAL", "LESS", "GREATER", "IN_INTERVAL", "OUT_INTERVAL"]


class _MonitorBase(_Strict):
    event: str = Field(min_length=1)
    comparison: Comparison
    lower: float | None = None
    upper: float | None = None
    value: float | None = None
    tolerance: float | None = Field(default=None, gt=0)

    @model_validator(mode="after")
    def _comparison_type_check(self):
        """The paper's comparison_type_check: the bounds a comparison needs, and only those."""
        need = {
            "EQUAL": {"value"}, "LESS": {"upper"}, "GREATER": {"lower"},
            "IN_INTERVAL": {"lower", "upper"}, "OUT_INTERVAL": {"lower", "upper"},
        }[self.comparison]
        allowed = need | ({"tolerance"} if self.comparison == "EQUAL" else set())
        given = {k for k in ("lower", "upper", "value", "tolerance") if getattr(self, k) is not None}
        if missing := need - given:
            raise ValueError(f"comparison {self.comparison} needs {', '.join(sorted(missing))}")
        if extra := given - allowed:
            raise ValueError(f"comparison {self.comparison} takes no {', '.join(sorted(extra))}")
        if self.lower is not None and self.upper is not None and self.lower >= self.upper:
            raise ValueError(f"lower ({self.lower}) must be below upper ({self.upper})")
        return self


class ExpressionMonitor(_MonitorBase):
    """Raises ``event`` when the POS / VEL / FORCE of an expression meets the comparison."""

    type: Literal["expression"]
    expression: str = Field(min_length=1)
    variable: Literal["POS", "VEL", "FORCE"] = "POS"


class ExternalMonitor(_MonitorBase):
    """Raises ``event`` when an externally computed value meets the comparison.

    Always available: ``state_time`` (s spent in the current state).  Scenes publish more,
    e.g. ``chest/drawer_joint``; perception publishes its measurements.
    """

    type: Literal["external"]
    variable: str = Field(min_length=1)


class CompositeMonitor(_Strict):
    """A monitor over other monitors of the program: one condition made of several.

    It has no comparison and no bounds: it holds or not, and its monitored value (in the
    trace) is 1.0 when it holds, 0.0 when it does not.  The listed monitors may be composite
    themselves (an ``all`` of ``any``) but may not list, directly or through others, this
    one.  Their own events are raised only if the task lists them too: a state that waits
    for "near and aligned" is not also woken by "near".  Level-triggered like every monitor.
    """

    event: str = Field(min_length=1)
    monitors: list[str] = Field(min_length=1, description=(
        "names of other monitors of the program (composite ones too), each once"))


class AllMonitor(CompositeMonitor):
    """Raises ``event`` when every monitor in ``monitors`` holds ("near and aligned").

    No comparison and no bounds: its monitored value is 1.0 when it holds, else 0.0.  The
    listed monitors' own events are raised only if the task lists them too.
    """

    type: Literal["all"]


class AnyMonitor(CompositeMonitor):
    """Raises ``event`` when at least one monitor in ``monitors`` holds ("near or late").

    No comparison and no bounds: its monitored value is 1.0 when it holds, else 0.0.  The
    listed monitors' own events are raised only if the task lists them too.
    """

    type: Literal["any"]


Monitor = Annotated[Union[ExpressionMonitor, ExternalMonitor, AllMonitor, AnyMonitor], Field(discriminator="type")]


# --- tasks and the program (§6.3, §6.4) -----------------------------------------------------

class Task(_Strict):
    """Constraints at three priorities (names in the program's ``constraints``) and monitors.

    A constraint that the next task lists too, at the same level, goes on across the
    transition (its trajectory is not restarted: ``controller.behaviours.Behaviour.carry_over``).

    ``support`` names what a legged robot stands on while the task runs: ``double`` (both
    soles, the default), ``left`` or ``right`` (one sole: the other swings).  The task's own
    constraints do not read it; it selects which of the platform's balance templates its
    safety level carries (the platform's support phases, ``knowledge.reasoner.merge_platform``).
    """

    safety: list[str] = []
    primary: list[str] = Field(min_length=1)
    auxiliary: list[str] = []
    monitors: list[str] = []
    support: Literal["double", "left", "right"] = "double"
    # the force sensor's reading when the task starts is its zero from then on (until a
    # task tares it again): the weight of a tool the hand holds, taken before it touches anything
    tare_force: bool = False
    # objects (scene names) the hand holds while the task runs: their frames move with
    # robot/tool, rigidly from where they are sensed, so expressions on them are controlled
    # (the bottom of a held rolling pin kept over a guide, however it sits in the hand)
    holds: list[str] = []


class State(_Strict):
    task: str = Field(min_length=1)
    timeout: float = Field(gt=0)  # [s] simulated time; raises the event ``timeout``
    transitions: dict[str, str] = Field(min_length=1)  # event → next state
    help: str = Field(default="", max_length=2000)  # the request for help when the run fails here
    # entered more often than this, the state raises the event ``repeats`` (after its own
    # monitors' events, as ``timeout``): the bound of a repeated round
    max_entries: Optional[int] = Field(default=None, ge=1, le=1_000_000)


BUILTIN_EVENTS = ("timeout", "fault", "repeats")
RESERVED_NAMES = ("t", "state")  # trace.csv's first columns


class Program(_Strict):
    """A task program: a state machine over tasks (the JSON contract of robohow)."""

    robohow: Literal[1] = Field(description="language version")
    name: str = Field(min_length=1)
    description: str = ""
    primitives: dict[str, Primitive] = {}
    expressions: dict[str, Expression] = Field(min_length=1)
    constraints: dict[str, Constraint] = Field(min_length=1)
    monitors: dict[str, Monitor] = {}
    tasks: dict[str, Task] = Field(min_length=1)
    states: dict[str, State] = Field(min_length=1)
    initial: str
    success: list[str] = Field(min_length=1)
    failure: list[str] = Field(min_length=1)

    def primitive(self, ref: PrimitiveRef) -> Primitive:
        return self.primitives[ref] if isinstance(ref, str) else ref

    def frames(self) -> set[str]:
        """Every frame a primitive of the program is attached to (``robot/tool``, ...),
        named ones and those written inline in an expression."""
        out = {p.object_frame for p in self.primitives.values()}
        for e in self.expressions.values():
            for ref in (getattr(e, "p1", None), getattr(e, "p2", None)):
                if ref is not None and not isinstance(ref, str):
                    out.add(ref.object_frame)
        return out

    def monitor_leaves(self, names: list[str]) -> list[str]:
        """The expression and external monitors that the monitors ``names`` read: composite
        monitors unfolded, recursively; in order of first appearance, each once."""
        leaves: dict[str, None] = {}
        seen: set[str] = set()
        todo = list(reversed(names))
        while todo:
            name = todo.pop()
            if name in seen:
                continue
            seen.add(name)
            m = self.monitors[name]
            if isinstance(m, CompositeMonitor):
                todo.extend(reversed(m.monitors))
            else:
                leaves[name] = None
        return list(leaves)


# --- cross-reference checks -----------------------------------------------------------------

def _check_references(program: Program) -> list[tuple[str, str]]:
    from controller.geometry import IllegalPrimitiveError, check_primitive_kinds

    errors: list[tuple[str, str]] = []
    for name in program.expressions:
        # expression names are trace column names: the reserved ones and dotted ones
        # (used by the other columns, e.g. monitor.<name>) would be ambiguous
        if name in RESERVED_NAMES or "." in name:
            errors.append((f"expressions.{name}", f"{name!r} cannot name an expression "
                                                  f"(reserved: {', '.join(RESERVED_NAMES)}; no '.')"))
    for name, expr in program.expressions.items():
        if isinstance(expr, JointExpression):
            continue
        kinds = []
        for slot in ("p1", "p2"):
            ref = getattr(expr, slot)
            if isinstance(ref, str) and ref not in program.primitives:
                errors.append((f"expressions.{name}.{slot}", f"unknown primitive {ref!r}"))
                kinds = None
                break
            kinds.append(program.primitive(ref).entity.type)
        if kinds:
            try:
                check_primitive_kinds(expr.type, *kinds)
            except IllegalPrimitiveError as exc:
                errors.append((f"expressions.{name}", str(exc)))

    for name, c in program.constraints.items():
        path = f"constraints.{name}"
        expr = program.expressions.get(c.expression)
        if expr is None:
            errors.append((f"{path}.expression", f"unknown expression {c.expression!r}"))
            continue
        is_joint = isinstance(expr, JointExpression)
        for field in ("target", "lower", "upper"):
            if isinstance(getattr(c, field, None), str) and getattr(c, field) != "current" and not is_joint:
                errors.append((f"{path}.{field}", f"{getattr(c, field)!r} is only meaningful on a joint expression"))
        if getattr(c, "lower", None) == "limit" or getattr(c, "upper", None) == "limit":
            if c.behaviour != "position_limit":
                errors.append((path, "'limit' bounds are joint position limits: use them with position_limit"))

    for name, m in program.monitors.items():
        if isinstance(m, ExpressionMonitor) and m.expression not in program.expressions:
            errors.append((f"monitors.{name}.expression", f"unknown expression {m.expression!r}"))
        elif isinstance(m, ExpressionMonitor) and isinstance(program.expressions[m.expression], JointExpression) \
                and program.expressions[m.expression].joint == "*":
            errors.append((f"monitors.{name}.expression", "a monitor watches one value: name a joint, not '*'"))

    for name, m in program.monitors.items():
        if not isinstance(m, CompositeMonitor):
            continue
        listed: set[str] = set()
        for i, ref in enumerate(m.monitors):
            path = f"monitors.{name}.monitors.{i}"
            if ref == name:
                errors.append((path, f"monitor {name!r} cannot list itself"))
            elif ref not in program.monitors:
                errors.append((path, f"unknown monitor {ref!r}"))
            elif ref in listed:
                errors.append((path, f"monitor {ref!r} is already listed"))
            listed.add(ref)
    errors += _monitor_cycles(program)

    for name, task in program.tasks.items():
        seen: dict[str, str] = {}
        for level in ("safety", "primary", "auxiliary"):
            for i, ref in enumerate(getattr(task, level)):
                if ref not in program.constraints:
                    errors.append((f"tasks.{name}.{level}.{i}", f"unknown constraint {ref!r}"))
                elif ref in seen:
                    errors.append((f"tasks.{name}.{level}.{i}",
                                   f"constraint {ref!r} is already in this task's {seen[ref]} level"))
                else:
                    seen[ref] = level
        for i, ref in enumerate(task.monitors):
            if ref not in program.monitors:
                errors.append((f"tasks.{name}.monitors.{i}", f"unknown monitor {ref!r}"))

    terminal = set(program.success) | set(program.failure)
    if both := set(program.success) & set(program.failure):
        errors.append(("success", f"states {sorted(both)} are both success and failure"))
    for i, s in enumerate(program.success):
        if s in program.states:
            errors.append((f"success.{i}", f"terminal state {s!r} must not also be a running state"))
    for i, s in enumerate(program.failure):
        if s in program.states:
            errors.append((f"failure.{i}", f"terminal state {s!r} must not also be a running state"))
    known_states = set(program.states) | terminal
    known = ", ".join(sorted(known_states))
    if program.initial not in program.states:
        errors.append(("initial", f"unknown state {program.initial!r} (running states: "
                                  f"{', '.join(sorted(program.states))})"))
    framed = {prim.object_frame.partition("/")[0] for prim in program.primitives.values()}
    for tname, task in program.tasks.items():
        for i, held in enumerate(task.holds):
            if held in ("robot", "world") or held not in framed:
                errors.append((f"tasks.{tname}.holds.{i}", f"{held!r} is no object the program's primitives "
                                                            f"are on (objects: {', '.join(sorted(framed - {'robot', 'world'})) or 'none'})"))
    for name, state in program.states.items():
        path = f"states.{name}"
        task = program.tasks.get(state.task)
        if task is None:
            errors.append((f"{path}.task", f"unknown task {state.task!r}"))
            continue
        raised = {program.monitors[m].event for m in task.monitors if m in program.monitors}
        raised |= set(BUILTIN_EVENTS)
        for event, target in state.transitions.items():
            if target not in known_states:
                errors.append((f"{path}.transitions.{event}", f"unknown state {target!r} (states: {known})"))
            if event not in raised:
                errors.append((f"{path}.transitions.{event}",
                               f"no monitor of task {state.task!r} raises {event!r} "
                               f"(raised: {', '.join(sorted(raised))})"))
    return errors


def _monitor_cycles(program: Program) -> list[tuple[str, str]]:
    """Cycles among composite monitors (a listing b listing a).

    A composite that lists itself, directly or through others, would need its own value to
    compute its value.  The message gives the cycle's path from the monitor of the cycle
    that comes first in the program; the error is on that monitor's field that starts the
    cycle.  Monitors that list each other in several cycles get at least one of them
    reported (there can be exponentially many); with it broken, the next shows.  (A monitor
    listing itself is reported by the caller.)
    """
    order = {name: k for k, name in enumerate(program.monitors)}
    edges = {name: [ref for ref in dict.fromkeys(m.monitors)
                    if ref != name and isinstance(program.monitors.get(ref), CompositeMonitor)]
             for name, m in program.monitors.items() if isinstance(m, CompositeMonitor)}
    errors, reported = [], set()
    state: dict[str, str] = {}  # "open" while on the current path, then "done"
    for root in edges:
        if root in state:
            continue
        state[root] = "open"
        path, stack = [root], [iter(edges[root])]
        while stack:
            ref = next(stack[-1], None)
            if ref is None:
                state[path.pop()] = "done"
                stack.pop()
            elif state.get(ref) == "open":
                cycle = path[path.index(ref):]
                k = min(range(len(cycle)), key=lambda i: order[cycle[i]])
                cycle = cycle[k:] + cycle[:k]
                if tuple(cycle) not in reported:
                    reported.add(tuple(cycle))
                    i = program.monitors[cycle[0]].monitors.index(cycle[1])
                    errors.append((f"monitors.{cycle[0]}.monitors.{i}",
                                   f"monitors listing each other in a cycle: {' -> '.join(cycle + cycle[:1])}"))
            elif ref not in state:
                state[ref] = "open"
                path.append(ref)
                stack.append(iter(edges[ref]))
    return errors


# --- entry points ---------------------------------------------------------------------------

_TYPE_MISMATCH = {"string_type", "float_type", "float_parsing", "int_type", "int_parsing", "literal_error",
                  "model_type", "model_attributes_type", "dict_type", "list_type", "bool_type", "bool_parsing"}


def _clean_loc(data: Any, loc: tuple) -> tuple[str, ...]:
    """Keep the parts of a pydantic location that are real keys/indices of the input.

    pydantic inserts union-branch tags in locations: the discriminator's value
    ('positioning', 'expression', 'joint') right after the union field, or a type name
    ('str', "literal['centre']") for plain unions.  A user wants the path of the field in
    their file.  A tag equal to the object's discriminator is dropped first, because it can
    also be a field name (an expression monitor has a field ``expression``).
    """
    out, cur = [], data
    for part in loc:
        if isinstance(cur, dict) and isinstance(part, str) and part in (cur.get("type"), cur.get("behaviour")) \
                and not getattr(cur, "_tag_seen", False):
            cur = _Tagged(cur)  # the discriminator tag of this object: skip it, once
            continue
        if isinstance(cur, dict) and part in cur:
            cur = cur[part]
            out.append(str(part))
        elif isinstance(cur, list) and isinstance(part, int) and 0 <= part < len(cur):
            cur = cur[part]
            out.append(str(part))
        elif isinstance(cur, dict) and isinstance(part, str) and part.isidentifier() and part not in cur \
                and not part[0].isupper() and part not in ("str", "float", "int"):
            out.append(part)  # a missing field: the path names it
            cur = None
        # anything else is a branch tag: skip it
    return tuple(out)


class _Tagged(dict):
    """A dict whose discriminator tag has been consumed in a location."""

    _tag_seen = True


def _format_pydantic(exc: ValidationError, data: Any) -> list[tuple[str, str]]:
    items = []
    for err in exc.errors():
        msg = err["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        msg = msg[0].lower() + msg[1:] if msg else msg
        items.append((_clean_loc(data, err["loc"]), err["type"], msg))
    # A type mismatch in one union branch is noise when another branch went deeper.
    kept = [it for it in items
            if not (it[1] in _TYPE_MISMATCH and any(len(o[0]) > len(it[0]) and o[0][:len(it[0])] == it[0]
                                                     for o in items))]
    merged: dict[tuple, list[str]] = {}
    for loc, kind, msg in kept:
        merged.setdefault(loc, [])
        if msg not in merged[loc]:
            merged[loc].append(msg)
    out = []
    for loc, msgs in merged.items():
        if len(msgs) > 1 and all(m.startswith("input should be") for m in msgs):
            msgs = ["input should be " + " or ".join(m[len("input should be "):] for m in msgs)]
        out.extend((".".join(loc), m) for m in msgs)
    return out


def program_from_data(data: Any) -> Program:
    """Validate already-parsed JSON/YAML data into a :class:`Program` or raise ProgramError."""
    if not isinstance(data, dict):
        raise ProgramError([("", f"a program is a JSON object, got {type(data).__name__}")])
    try:
        program = Program.model_validate(data)
    except ValidationError as exc:
        raise ProgramError(_format_pydantic(exc, data)) from None
    if errors := _check_references(program):
        raise ProgramError(errors)
    return program


def load_program(path: str | Path) -> Program:
    """Read a JSON (or YAML: .yaml / .yml) program file and validate it.

    The file is read by :func:`controller.documents.read_document`: at most 4 MiB, 64
    levels of nesting, bounded YAML aliases, no duplicate keys; each limit passed is a
    :class:`ProgramError` naming the file.
    """
    try:
        data = read_document(path)
    except DocumentError as exc:
        raise ProgramError([("", str(exc))]) from None
    return program_from_data(data)


def json_schema() -> dict:
    """The published JSON Schema of a program."""
    schema = Program.model_json_schema()
    # coordinates may be written {"x":..,"y":..,"z":..} or [x, y, z]
    triple = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
    for name in ("Vector3", "UnitVector3"):
        if name in schema.get("$defs", {}):
            schema["$defs"][name] = {"anyOf": [schema["$defs"][name], triple],
                                     "description": schema["$defs"][name].get("description", "")}
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = "https://robohow.invalid/schema/program-v1.json"
    return schema
