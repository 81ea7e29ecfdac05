"""A kinematic dry run of a task program: geometric feasibility before the physics.

Before a program is simulated, the dry run tells whether each state's monitors are reached
within the joint limits at the scene's object poses.  It builds the same scene as the run
(:func:`sim.scene.build_scene` in a headless PyBullet world without visual shapes: same
seed, placement and part, so the same object poses and the robot's start posture) and then
never steps the physics: at :data:`DRY_RUN_RATE` (half the run's control rate) it

1. reads the object frames and published values (sim.scene) and the robot's kinematic
   signals (the base's tilt and height from the kinematic model),
2. steps the same controller as the run (:func:`planner.runner.make_controller`) and the
   same state machine on its events,
3. integrates the commanded velocities on the kinematic model, as a perfect robot would:
   q ← q ⊕ q̇ dt on the configuration space (``RobotKinematics.integrate``: a planar or
   floating base moves as the QP commands it; a humanoid's soles stay put because its
   balance template holds them); the measured velocity of the next step is the command.

Where only the physics decides, a kinematic stand-in is used (:mod:`planner.grasp_standin`:
the pads stop on what is between them, a grasped part follows the hand, the grip force
reads the gripper's rated force while the pads press); the wrist's force sensor, where the
platform has one, reads zero (nothing touches anything), so compliant positioning holds its
set-point exactly.  What the stand-ins cannot give, the dry run does not claim:

* a state whose task regulates a force (``physical_interaction``, ``force_limit``) or whose
  monitors read one (``FORCE``) is **not checked**: the dry run stops there, ``ok`` up to
  that state and ``complete`` False, saying so;
* a state whose goal reads only object frames or object values (a drawer's opening, a
  door's angle, ``chest/drawer_joint``) can only progress while the stand-in holds a part
  of that object: when such a state stalls or times out with nothing of it gripped, it is
  not checked either (a push, a spring or gravity might have moved the object).

A state ends as in a run (a monitor's event, its timeout, the time budget) or when it
**stalls**: for :data:`STALL_WINDOW` seconds none of its goal monitors (those whose event
leads to a non-failure state) came :data:`PROGRESS_EPS` nearer to holding, and the robot
moved less than :data:`MOTION_EPS` (every joint and base coordinate): the QP is saturated,
the usual case at a joint limit, and more time will not help.  A state that waits for its
own timeout (``timeout`` leads to a non-failure state) never stalls.

A failed state says which monitor stayed how far from holding (its closest value), which
joints were at a limit, which safety inequalities bound the motion and which primary
constraints stayed unmet.  The cost is reported in wall time; it is a fraction of the
run's (no contacts, no physics sub-steps, no recording).
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from controller import language as lang
from planner.grasp_standin import GraspStandIn
from planner.runner import (RunConfig, RunError, budget_of, check_program, kinematics_of, make_controller,
                            map_sources)
from planner.sensing import SceneTruth, Sensing
from planner.state_machine import StateMachine

__all__ = ["DryRun", "StateOutcome", "MonitorGap", "dry_run", "DRY_RUN_RATE", "STALL_WINDOW", "PROGRESS_EPS", "MOTION_EPS",
           "REACHED", "FAILED", "TIMEOUT", "STALLED", "NOT_CHECKED", "BUDGET"]

#: Hz, the dry run's control rate: half the run's.  The controller's rows are first-order
#: laws ẏ = K (y_d − y) with K ≤ 10 /s, so K dt ≤ 0.17 and the discrete motion stays close
#: to the continuous one (the shipped programs reach every state within 0.05 s of their
#: 120 Hz dry run); half the steps, half the cost.
DRY_RUN_RATE = 60.0
STALL_WINDOW = 1.0  #: s without progress (and without motion) that ends a state as stalled
PROGRESS_EPS = 1e-4  #: how much nearer to holding a goal monitor must come to be progress [its unit]
MOTION_EPS = 1e-3  #: m or rad: a robot that moved less over the window is at rest
LIMIT_EPS = 5e-3  #: m or rad: a joint this near a limit is at it
UNMET_EPS = 1e-3  #: a primary row whose slack [its unit / s] exceeds this was not met

# a state's end
REACHED = "reached"  # a monitor's event led to the next (non-failure) state
FAILED = "failed"  # an event (a guard monitor, a fault) led to a failure state
TIMEOUT = "timeout"  # its timeout passed
STALLED = "stalled"  # no progress, no motion (module docstring)
NOT_CHECKED = "not checked"  # only the physics can tell (module docstring)
BUDGET = "budget"  # the program's time budget ran out

_FORCE_DRIVEN = ("physical_interaction", "force_limit")


@dataclass(frozen=True)
class MonitorGap:
    """How near one monitor came to holding in a state."""

    monitor: str
    reads: str  # the expression (and POS / VEL / FORCE) or the external value
    condition: str  # e.g. "< 0.008"
    closest: float  # its value when it was nearest to holding (NaN: never measured)
    final: float  # its value when the state ended
    gap: float  # how far ``closest`` stayed from holding (0: it held)

    def text(self) -> str:
        return (f"{self.monitor} ({self.reads} {self.condition}) stayed {_num(self.gap)} from holding "
                f"(closest {_num(self.closest)}, last {_num(self.final)})")

    def to_json(self) -> dict:
        return {"monitor": self.monitor, "reads": self.reads, "condition": self.condition,
                "closest": _json_num(self.closest), "final": _json_num(self.final), "gap": _json_num(self.gap)}


@dataclass(frozen=True)
class StateOutcome:
    """How one state of the dry run ended."""

    state: str
    task: str
    status: str  # REACHED, FAILED, TIMEOUT, STALLED, NOT_CHECKED, BUDGET
    event: Optional[str] = None  # the event taken (None: stalled or not checked)
    target: Optional[str] = None  # the state it led to
    start_s: float = 0.0  # simulated time it started at
    duration_s: float = 0.0
    steps: int = 0
    fired: tuple[MonitorGap, ...] = ()  # the monitors that raised the event taken, at that instant
    goals: tuple[MonitorGap, ...] = ()  # how near each goal monitor came
    at_limits: tuple[str, ...] = ()  # joints at a position limit when it ended
    binding: tuple[str, ...] = ()  # safety inequalities that bound the motion when it ended
    unmet: tuple[str, ...] = ()  # primary constraints not met when it ended
    holding: Optional[str] = None  # what the pads held when it ended (None: no gripper)
    note: str = ""

    @property
    def failed(self) -> bool:
        return self.status in (FAILED, TIMEOUT, STALLED, BUDGET)

    def reasons(self) -> list[str]:
        """What happened in this state, in lines (the first says how it ended)."""
        head = f"{self.state} (task {self.task})"
        if self.status == NOT_CHECKED:
            return [f"{head} not checked: {self.note}"]
        if self.status == REACHED:
            return [f"{head} reached '{self.event}' -> {self.target} after {self.duration_s:.2f} s"]
        end = {FAILED: f"ended in {self.target} on '{self.event}'", TIMEOUT: f"timed out ({self.target})",
               STALLED: "stalled (no progress, the robot at rest)",
               BUDGET: "ran out of the program's time budget"}[self.status]
        lines = [f"{head} {end} after {self.duration_s:.2f} s" + (f": {self.note}" if self.note else "")]
        lines += [f"{m.monitor} held: {m.reads} = {_num(m.final)} ({m.condition})" for m in self.fired]
        if self.status != FAILED:
            lines += [m.text() for m in self.goals if m.gap > 0]
        if self.at_limits:
            lines.append("at joint limits: " + ", ".join(self.at_limits))
        if self.binding:
            lines.append("safety constraints at their bounds: " + ", ".join(self.binding))
        if self.unmet:
            lines.append("primary constraints not met: " + ", ".join(self.unmet))
        if self.holding is not None:
            lines.append(f"the pads held {self.holding}")
        return lines

    def to_json(self) -> dict:
        return {"state": self.state, "task": self.task, "status": self.status, "event": self.event,
                "target": self.target, "start_s": round(self.start_s, 6), "duration_s": round(self.duration_s, 6),
                "steps": self.steps, "fired": [m.to_json() for m in self.fired],
                "goals": [m.to_json() for m in self.goals], "at_limits": list(self.at_limits),
                "binding": list(self.binding), "unmet": list(self.unmet), "holding": self.holding,
                "note": self.note}


@dataclass(frozen=True)
class DryRun:
    """The verdict of a dry run: ``ok`` when no checked state failed; ``complete`` when the
    program reached a success state (not when it stopped at a state only the physics can
    tell)."""

    ok: bool
    complete: bool
    final_state: str
    states: tuple[StateOutcome, ...]
    robot: str
    seed: int
    placement: str
    sim_time_s: float  # the kinematic motion's duration
    wall_time_s: float  # the dry run's cost, scene building included
    steps: int
    control_rate: float
    scene: dict = field(default_factory=dict)

    @property
    def failure(self) -> Optional[StateOutcome]:
        return next((s for s in self.states if s.failed), None)

    @property
    def path(self) -> list[str]:
        """The states passed, and the state it ended in when a transition led there."""
        names = [s.state for s in self.states if s.status != NOT_CHECKED]
        last = self.states[-1] if self.states else None
        if last is not None and last.target is not None and last.status != NOT_CHECKED:
            names.append(last.target)
        return names

    def summary(self) -> str:
        """One line: the path and the cost."""
        path = " -> ".join(self.path) or "nothing"
        cost = f"in {self.wall_time_s:.2f} s wall ({self.sim_time_s:.2f} s of motion, {self.steps} steps)"
        if not self.ok:
            return f"dry run: {path} FAILED {cost}"
        if self.complete:
            return f"dry run: {path} reached {cost}"
        rest = self.states[-1]
        return f"dry run: {path} checked {cost}; {rest.state} not checked: {rest.note}"

    def reasons(self) -> list[str]:
        """Why it failed (or, when ok, what it could not check), in lines."""
        if not self.ok:
            return self.failure.reasons()
        if not self.complete:
            return self.states[-1].reasons()
        return []

    def request_for_help(self, what: str) -> list[str]:
        """A request for help like the knowledge base's (planner.kb_cli), for a failed dry run."""
        where = f"seed {self.seed}, {self.placement}"
        return ([f"I cannot do {what} with {self.robot} here ({where}). Please help.",
                 "What I cannot do (a kinematic dry run of the program, no physics):"]
                + [("  - " if i == 0 else "      ") + line for i, line in enumerate(self.reasons())]
                + ["What would make it possible:",
                   "  - the object where the robot can do it: another --seed or --placement, or the object moved",
                   "  - or another robot, or a program that fits this scene (--program)",
                   "(to run it in simulation all the same: --no-feasibility-check)"])

    def to_json(self) -> dict:
        return {"ok": self.ok, "complete": self.complete, "final_state": self.final_state, "path": self.path,
                "robot": self.robot, "seed": self.seed, "placement": self.placement,
                "sim_time_s": round(self.sim_time_s, 6), "wall_time_s": round(self.wall_time_s, 3),
                "steps": self.steps, "control_rate": self.control_rate, "scene": self.scene,
                "states": [s.to_json() for s in self.states]}


def dry_run(program: lang.Program, platform, models: Sequence, *, seed: int = 0, placement: str = "near",
            anchor_role: str = "HandlePoint", kinds: Sequence = (), part: Optional[str] = None,
            solver: str = "daqp", control_rate: float = DRY_RUN_RATE,
            max_sim_time: Optional[float] = None) -> DryRun:
    """Dry-run ``program`` on ``platform`` in the scene of ``models`` (as
    :func:`planner.runner.simulate` builds it; module docstring).  Raises RunError where a
    run would (an object the scene cannot place, a program that cannot run here)."""
    from sim.articulated import UnbuildableObjectError
    from sim.scene import PlacementError, build_scene
    from sim.world import LoadError, World

    wall0 = time.perf_counter()
    world = World(gui=False, visual_shapes=False)  # never rendered
    try:
        try:
            scene = build_scene(world, platform, models, seed=seed, placement=placement,
                                anchor_role=anchor_role, kinds=kinds, part=part)
        except (PlacementError, UnbuildableObjectError, LoadError) as exc:
            raise RunError(str(exc)) from None
        budget = budget_of(program, RunConfig(max_sim_time=max_sim_time))
        return _Loop(program, platform, scene, solver, 1.0 / control_rate, budget,
                     task_objects=[m.scene_name for m in models]).run(wall0)
    finally:
        world.close()


class _KinematicTruth(SceneTruth):
    """The scene's values with the robot's from the kinematic model: the base's tilt and
    height, and the grip force of the stand-in (objects: as the scene has them)."""

    name = "dry run"

    def __init__(self, scene, kin, grasp: GraspStandIn):
        super().__init__(scene)
        self.kin, self.grasp = kin, grasp

    def update(self, t: float) -> None:
        from sim.scene import base_signals

        values = {**self.scene.object_values(), **base_signals(*self.kin.base_pose())}
        if self.scene.robot.description.gripper is not None:
            values["robot/grip_force"] = self.grasp.grip_force
        values.update(self.sole_forces())
        self._values = values

    def sole_forces(self) -> dict:
        """``robot/<sole>_force`` of every sole with a footprint, as the kinematic model
        stands: the robot's weight shared by the soles within 1 mm of the floor (or below
        it: a perfect robot lowers its foot through the floor), 0 N for a sole above it."""
        d = self.scene.robot.description
        foot_links = {f.link for f in d.feet}
        soles = [a for a, fr in d.frames.items() if fr.parent_link in foot_links]
        if not soles:
            return {}
        if not hasattr(self, "_weight"):
            import pinocchio as pin

            self._weight = float(pin.computeTotalMass(self.kin.model)) * 9.81
        down = {a: self.kin.frame_state(f"robot/{a}").position[2] <= 1e-3 for a in soles}
        n = sum(down.values())
        return {f"robot/{a}_force": (self._weight / n if down[a] else 0.0) for a in soles}


class _Loop:
    """One dry run in a built scene: the run's controller set-up (planner.runner) on the
    kinematic model, the stand-in, the state machine; :meth:`run` is the loop of the module
    docstring."""

    def __init__(self, program, platform, scene, solver: str, dt: float, budget: float, *,
                 task_objects: Sequence[str] = ()):
        self.program, self.platform, self.scene, self.dt, self.budget = program, platform, scene, dt, budget
        self.kin = kinematics_of(platform, scene.robot)
        self.grasp = GraspStandIn(platform, self.kin, scene.objects)

        def root_pose(obj: str):
            body = scene.objects[obj]
            return body.link_pose(body.model.root)

        sources = [_KinematicTruth(scene, self.kin, self.grasp)] + map_sources(
            program, scene, task_objects, lambda alias: self.kin.frame_state(f"robot/{alias}").position)
        self.sensing = Sensing(sources, scene.link_state, root_pose)
        zero = np.zeros(6)
        self.controller = make_controller(program, platform, self.kin, self.sensing.frame, solver=solver,
                                          wrench=lambda: zero)
        self.sensing.update(0.0)
        check_program(self.controller, program, platform, dict(self.sensing.values))

    def run(self, wall0: float) -> DryRun:
        program, kin, controller, dt = self.program, self.kin, self.controller, self.dt
        machine = StateMachine(program)
        outcomes: list[StateOutcome] = []
        t, steps = 0.0, 0
        qdot = np.zeros(kin.n)
        controller.new_step(qdot)
        watch = self._enter(machine.state, 0.0, outcomes)
        while watch is not None:
            if t >= self.budget:
                tr = machine.give_up(t, "budget")
                outcomes.append(watch.finish(BUDGET, t, None, event=tr.event, target=tr.target,
                                             note=f"{self.budget:.1f} s in all"))
                break
            controller.new_step(qdot)
            self.sensing.update(t)
            external = dict(self.sensing.values, state_time=machine.time_in_state(t))
            result = controller.step(t, dt, external=external)
            watch.observe(t, external, result)
            tr = machine.handle(t, result.events)
            if tr is None and watch.stalled(t):
                outcomes.append(watch.finish(STALLED, t, result))
                break
            if tr is not None:
                status = REACHED if tr.target not in program.failure else (
                    TIMEOUT if tr.event == "timeout" else FAILED)
                outcomes.append(watch.finish(status, t, result, event=tr.event, target=tr.target,
                                             note=result.fault or ""))
                if machine.finished:
                    break
                watch = self._enter(machine.state, t, outcomes)
                if watch is None:
                    break
                external["state_time"] = 0.0
                result = controller.step(t, dt, external=external)
                watch.observe(t, external, result)
            qdot = self.grasp.limit(np.asarray(result.qdot, float), dt)
            kin.integrate(qdot, dt)
            self.grasp.follow(dt)
            t += dt
            steps += 1
        ok = not any(o.failed for o in outcomes)
        scene = self.scene
        return DryRun(ok=ok, complete=ok and machine.succeeded, final_state=machine.state, states=tuple(outcomes),
                      robot=self.platform.name, seed=scene.seed, placement=scene.placement, sim_time_s=t,
                      wall_time_s=time.perf_counter() - wall0, steps=steps, control_rate=1.0 / dt,
                      scene={"anchor": [round(float(v), 6) for v in scene.anchor],
                             "object_yaw": round(float(scene.object_yaw), 6)})

    def _enter(self, state: str, t: float, outcomes: list) -> Optional["_StateWatch"]:
        """Start ``state``'s task; None (and a NOT_CHECKED outcome) when only the physics can
        tell how it ends."""
        task_name = self.program.states[state].task
        why = _needs_physics(self.program, task_name)
        if why:
            outcomes.append(StateOutcome(state, task_name, NOT_CHECKED, start_s=t, note=why))
            return None
        self.sensing.start_state()
        self.controller.start_task(task_name, t)
        return _StateWatch(self, state, t)


def _needs_physics(program: lang.Program, task_name: str) -> str:
    """Why a task's outcome is the physics' alone ('' when the dry run can tell)."""
    task = program.tasks[task_name]
    forced = [c for level in ("safety", "primary", "auxiliary") for c in getattr(task, level)
              if program.constraints[c].behaviour in _FORCE_DRIVEN]
    if forced:
        return ("its task regulates a force (" + ", ".join(f"{c}: {program.constraints[c].behaviour}"
                                                          for c in forced) + "): only the physics can tell")
    felt = [m for m in program.monitor_leaves(task.monitors)
            if isinstance(program.monitors[m], lang.ExpressionMonitor) and program.monitors[m].variable == "FORCE"]
    if felt:
        return f"its monitors read a force ({', '.join(felt)}): only the physics can tell"
    return ""


class _StateWatch:
    """What one state did: how near its goal monitors came, whether it still progresses."""

    def __init__(self, loop: _Loop, state: str, t0: float):
        program = loop.program
        self.loop, self.state, self.t0 = loop, state, t0
        spec = program.states[state]
        self.task = spec.task
        failure = set(program.failure)
        goal_events = {e for e, target in spec.transitions.items() if target not in failure}
        goals = [m for m in program.tasks[self.task].monitors if program.monitors[m].event in goal_events]
        self.leaves = program.monitor_leaves(goals)
        self.waits_for_timeout = "timeout" in goal_events
        c = loop.controller
        self.runtimes = {m: c.monitor_runtime(m) for m in self.leaves}
        self.best = {m: math.inf for m in self.leaves}
        self.closest = {m: math.nan for m in self.leaves}
        self.final = {m: math.nan for m in self.leaves}
        self.last_progress = t0
        self.samples: deque = deque()  # (t, q) every 0.1 s, the last window's
        self.steps = 0

    def observe(self, t: float, external: dict, result) -> None:
        c = self.loop.controller
        for m, rt in self.runtimes.items():
            x = c.monitored_value(rt, external)
            g = _gap(rt.comparison, x)
            if g < self.best[m] - PROGRESS_EPS:
                self.last_progress = t
            if g < self.best[m]:
                self.best[m], self.closest[m] = g, x
            self.final[m] = x
        if not self.samples or t - self.samples[-1][0] >= 0.1 - 1e-9:
            self.samples.append((t, self.loop.kin.q_ctrl.copy()))
            while len(self.samples) > 1 and t - self.samples[1][0] >= STALL_WINDOW:
                self.samples.popleft()
        self.steps += 1
        self.external, self.result = external, result

    def stalled(self, t: float) -> bool:
        if self.waits_for_timeout or not self.leaves:
            return False
        if t - self.last_progress < STALL_WINDOW or t - self.samples[0][0] < STALL_WINDOW:
            return False
        return float(np.max(np.abs(self.loop.kin.q_ctrl - self.samples[0][1]))) < MOTION_EPS

    def finish(self, status: str, t: float, result, *, event: Optional[str] = None,
               target: Optional[str] = None, note: str = "") -> StateOutcome:
        loop, program = self.loop, self.loop.program
        goals = tuple(self._gap_of(m) for m in self.leaves)
        fired = ()
        if event is not None and event not in ("timeout", "fault", "budget"):
            raised = [m for m in program.tasks[self.task].monitors if program.monitors[m].event == event]
            fired = tuple(self._reading(m) for m in program.monitor_leaves(raised))
        if status in (STALLED, TIMEOUT, BUDGET):
            physics = self._needs_object_motion(goals)
            if physics:
                status, note, event, target = NOT_CHECKED, physics, None, None
        end = status not in (REACHED, NOT_CHECKED)
        return StateOutcome(
            self.state, self.task, status, event=event, target=target, start_s=self.t0, duration_s=t - self.t0,
            steps=self.steps, fired=fired, goals=goals,
            at_limits=self._at_limits(result) if end else (), binding=self._binding(result) if end and result else (),
            unmet=self._unmet(result) if end and result else (),
            holding=(loop.grasp.describe() or "nothing") if loop.grasp.active else None, note=note)

    # --- readings ------------------------------------------------------------------------
    def _gap_of(self, m: str) -> MonitorGap:
        reads, cond = _describe(self.loop.program.monitors[m])
        return MonitorGap(m, reads, cond, self.closest[m], self.final[m], self.best[m])

    def _reading(self, m: str) -> MonitorGap:
        c = self.loop.controller
        rt = c.monitor_runtime(m)
        x = c.monitored_value(rt, self.external)
        reads, cond = _describe(self.loop.program.monitors[m])
        return MonitorGap(m, reads, cond, x, x, _gap(rt.comparison, x))

    def _needs_object_motion(self, goals) -> str:
        """Why an unreached goal is the physics' (module docstring), or ''."""
        program, grasp = self.loop.program, self.loop.grasp
        for g in goals:
            if g.gap <= 0:
                continue
            objects = _object_only(program, program.monitors[g.monitor], self.loop.scene.objects)
            if objects and not any(grasp.holds_part_of(o) for o in objects):
                return (f"its goal {g.monitor} reads only {', '.join(sorted(objects))}, which moves in the dry run "
                        "only while the pads hold a part of it, and they held none: only the physics can tell")
        return ""

    def _at_limits(self, result) -> tuple[str, ...]:
        """Joints at a position limit: within :data:`LIMIT_EPS` of it, or held by it (the
        joint's velocity bound, which the limit makes K (limit − q), is the one the
        command sits on, and it is tighter than the joint's velocity limit)."""
        kin, c = self.loop.kin, self.loop.controller
        qdot = np.asarray(result.qdot, float) if result is not None else np.zeros(kin.n)
        box_lo, box_hi = c.last_box if c.last_box is not None else (-c.qdot_limit, c.qdot_limit)
        out = []
        for k in range(len(kin.base_dofs), kin.n):
            q, vmax = kin.q_ctrl[k], c.qdot_limit[k]
            for side, limit, bound in (("lower", kin.lower_limits[k], box_lo[k]),
                                       ("upper", kin.upper_limits[k], box_hi[k])):
                if not math.isfinite(limit):
                    continue
                away = abs(q - limit)
                held = abs(qdot[k] - bound) <= 1e-6 + 1e-3 * abs(bound) and abs(bound) < 0.99 * vmax
                if away < LIMIT_EPS or (held and away < 0.1):
                    out.append(f"{kin.controlled_joints[k]} {away:.3g} from its {side} limit {limit:.4g}")
        return tuple(out)

    def _binding(self, result) -> tuple[str, ...]:
        names, A, lo, hi = self.loop.controller.level_rows("safety")
        y = A @ np.asarray(result.qdot, float)
        out = []
        for name, yi, l, h in zip(names, y, lo, hi):
            if l == h:
                continue  # an equality (held soles): not a bound
            for side, b in (("lower", l), ("upper", h)):
                if math.isfinite(b) and abs(b) < 1e8 and abs(yi - b) <= 1e-6 + 1e-3 * abs(b):
                    out.append(f"{name} ({side})")
        return tuple(out)

    def _unmet(self, result) -> tuple[str, ...]:
        if "primary" not in result.slack_levels:
            return ()
        c = self.loop.controller
        slack = result.slacks[result.slack_levels.index("primary")]
        names = c.level_rows("primary")[0]
        worst = sorted(((abs(float(s)), n) for s, n in zip(slack, names) if abs(float(s)) > UNMET_EPS), reverse=True)
        out = []
        for _, name in worst[:4]:
            base, _, joint = name.partition("[")
            expr = self.loop.program.constraints[base].expression
            y = c.expression_value(f"{expr}[{joint}" if joint else expr).value
            sp = c.last_setpoints.get(name, math.nan)
            out.append(f"{name} ({expr} = {_num(y)}, {_wanted(self.loop.program.constraints[base], sp)})")
        return tuple(out)


def _gap(comparison, x: float) -> float:
    """How far ``x`` is from meeting ``comparison`` (0 when it holds; inf when NaN)."""
    if math.isnan(x):
        return math.inf
    k = comparison.kind
    if k == "LESS":
        return max(x - comparison.upper, 0.0)
    if k == "GREATER":
        return max(comparison.lower - x, 0.0)
    if k == "IN_INTERVAL":
        return max(comparison.lower - x, x - comparison.upper, 0.0)
    if k == "OUT_INTERVAL":
        return max(min(x - comparison.lower, comparison.upper - x), 0.0)
    tol = 1e-3 if comparison.tolerance is None else comparison.tolerance
    return max(abs(x - comparison.value) - tol, 0.0)


def _describe(m) -> tuple[str, str]:
    """(what a leaf monitor reads, its condition) in words."""
    reads = f"{m.expression} {m.variable}" if isinstance(m, lang.ExpressionMonitor) else m.variable
    if isinstance(m, lang.ExpressionMonitor) and m.variable == "POS":
        reads = m.expression
    k = m.comparison
    if k == "LESS":
        return reads, f"< {m.upper:g}"
    if k == "GREATER":
        return reads, f"> {m.lower:g}"
    if k in ("IN_INTERVAL", "OUT_INTERVAL"):
        return reads, f"{'in' if k == 'IN_INTERVAL' else 'outside'} [{m.lower:g}, {m.upper:g}]"
    return reads, f"= {m.value:g} ± {m.tolerance if m.tolerance is not None else 1e-3:g}"


def _object_only(program: lang.Program, m, objects) -> set[str]:
    """The scene objects a leaf monitor reads when it reads nothing of the robot (empty
    otherwise): an object's published value, or an expression between object (and world)
    frames only."""
    if isinstance(m, lang.ExternalMonitor):
        obj = m.variable.partition("/")[0]
        return {obj} if obj in objects and "/" in m.variable else set()
    expr = program.expressions[m.expression]
    if not isinstance(expr, lang.GeometricExpression):
        return set()
    frames = [program.primitive(ref).object_frame for ref in (expr.p1, expr.p2)]
    if any(f.startswith("robot/") for f in frames):
        return set()
    return {f.partition("/")[0] for f in frames if f != "world"}


def _wanted(c, setpoint: float) -> str:
    """What a constraint asks of its expression, in words."""
    if math.isfinite(setpoint):
        return f"set-point {_num(setpoint)}"
    if c.behaviour in ("position_limit", "velocity_limit", "force_limit"):
        bounds = [f"{side} {getattr(c, side)}" for side in ("lower", "upper") if getattr(c, side) is not None]
        return f"{c.behaviour} {', '.join(bounds)}"
    return c.behaviour


def _num(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.4g}"


def _json_num(x: float):
    return float(x) if x is not None and math.isfinite(x) else None
