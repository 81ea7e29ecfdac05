"""Run a task program on a simulated robot: the state machine over the task controller.

:func:`run_loop` is the one run loop of every scene.  At the control rate it

1. reads the robot's sensors (joints, base, the wrench at the hand),
2. updates the sensing sources (:mod:`planner.sensing`: the simulation's truth, perception)
   and merges their values and object frames,
3. steps the controller of the active task,
4. lets the state machine act on the monitors' events (a new task starts at once, from the
   same measurements),
5. commands the platform, hands the step to the recorders, and steps the physics.

It names no object kind and no robot: the scene, the platform and the sources come in
built.  Recording (trace, video) is done by :class:`Recorder` objects (``planner.recording``).

The run ends in a success or failure state: when the simulated-time budget is spent the
state machine goes to the program's first failure state (event ``budget``); a Ctrl-C or
SIGTERM ends the run where it is (``interrupted``), keeping what was recorded so far.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import Callable, Optional, Protocol, Sequence

import numpy as np

from controller.behaviours import PlatformDefaults
from controller.controller import StepResult, TaskController
from controller.forces import LowPass
from controller.kinematics import FrameAlias, KinematicsError, RobotKinematics
from controller.language import Program, ProgramError
from planner.console import Terminated
from planner.sensing import OBSTACLE_FRAME_PREFIX, NearestObstacles, Sensing, SceneTruth
from planner.state_machine import StateMachine

__all__ = ["RunError", "RunConfig", "RunResult", "Recorder", "LoopState", "run_loop", "simulate",
           "run_program", "scene_sensing", "MAX_SIM_TIME", "make_kinematics", "kinematics_of", "sense_robot", "make_controller",
           "check_program", "budget_of"]

MAX_SIM_TIME = 1800.0  #: s, the cap of a run's simulated-time budget


class RunError(ValueError):
    """Bad input for a run (unknown robot or object, program that cannot run here)."""


@dataclass
class RunConfig:
    robot: str = "panda"
    object: str = "chest_of_drawers"  # for run_program: the knowledge-base object to build
    seed: int = 0
    placement: str = "near"
    gui: bool = False
    video: bool = False
    solver: str = "daqp"
    control_rate: float = 120.0  # [Hz]
    max_sim_time: float | None = None  # [s]; default: the sum of the state timeouts + 1, capped
    hide_object: bool = False  # the task's object invisible to cameras (a test of a search that fails)


@dataclass
class RunResult:
    success: bool  # the robot's verdict: the program ended in a success state
    final_state: str
    sim_time_s: float
    wall_time_s: float
    transitions: list[dict]
    q_final: dict[str, float]
    trace_header: list[str]
    trace: list[list]
    scene_values: dict[str, float]  # the simulation's truth at the end
    faults: list[str] = field(default_factory=list)
    truncated_steps: int = 0
    control_steps: int = 0
    step_time_us: dict[str, float] = field(default_factory=dict)
    frames: list[np.ndarray] = field(default_factory=list)
    interrupted: bool = False
    budget_s: float = 0.0
    scene: dict = field(default_factory=dict)  # what the scene drew (anchor, yaw, placement)
    sensing: dict = field(default_factory=dict)  # the perception sources' records, by source
    largest_slacks: dict = field(default_factory=dict)  # constraint -> its largest QP slack (SlackRecorder)


@dataclass
class LoopState:
    """What the recorders see of one control step."""

    t: float
    state: str
    machine: StateMachine
    controller: TaskController
    result: Optional[StepResult]
    external: dict
    finished: bool
    diagnostics: dict = field(default_factory=dict)  # the sources' errors against the truth (for the record)


class Recorder(Protocol):
    def start(self, controller: TaskController, program: Program, external: dict) -> None: ...

    def record(self, step: LoopState) -> None: ...


def budget_of(program: Program, cfg: RunConfig) -> float:
    """The run's simulated-time budget [s]: ``cfg.max_sim_time``, else the sum of the state
    timeouts + 1 s, or for a program whose states loop (a walk's step cycles: no state count
    bounds it) :data:`MAX_SIM_TIME`; at most :data:`MAX_SIM_TIME`."""
    if cfg.max_sim_time:
        budget = cfg.max_sim_time
    elif loops(program):
        budget = MAX_SIM_TIME
    else:
        budget = sum(s.timeout for s in program.states.values()) + 1.0
    return min(float(budget), MAX_SIM_TIME)


def loops(program: Program) -> bool:
    """Whether some state of ``program`` can be entered again (its transitions have a cycle)."""
    done: set = set()
    path: set = set()

    def visit(name: str) -> bool:
        if name in path:
            return True
        if name in done or name not in program.states:
            return False
        path.add(name)
        found = any(visit(t) for t in program.states[name].transitions.values())
        path.discard(name)
        done.add(name)
        return found

    return any(visit(n) for n in program.states)


def make_kinematics(platform, base_position, base_yaw: float) -> RobotKinematics:
    from sim.platform import BASE_VELOCITY_BOX

    aliases = {k: FrameAlias(f.parent_link, f.xyz, f.rpy) for k, f in platform.frames.items()}
    try:
        return RobotKinematics(platform.urdf, controlled_joints=platform.controlled_joints, mimic=platform.mimic,
                               aliases=aliases, base=platform.base_kind, base_position=base_position,
                               base_yaw=base_yaw, base_velocity_limits=BASE_VELOCITY_BOX.get(platform.base_kind))
    except KinematicsError as exc:
        raise RunError(f"{platform.name}: {exc}") from None


def kinematics_of(platform, robot) -> RobotKinematics:
    """The kinematics of ``platform`` where the simulated ``robot`` stands, in its posture."""
    P0, R0, _ = robot.base_state()
    kin = make_kinematics(platform, P0, math.atan2(R0[1, 0], R0[0, 0]))
    sense_robot(kin, robot)
    return kin


_BASE_TWIST = {"planar": [0, 1, 5], "floating": [0, 1, 2, 3, 4, 5]}  # the base variables in (v, ω)


def sense_robot(kin: RobotKinematics, robot) -> np.ndarray:
    """The simulated robot's joints and base into the kinematics; returns the measured
    controller velocities (the base's twist components in its own frame, then the joints)."""
    nb = len(kin.base_dofs)
    twist = None
    if nb:
        P, R, twist = robot.base_state()
        kin.set_base_pose(P, R, refresh=False)
    kin.set_ordered_positions(kin.joint_names, robot.joint_positions(kin.joint_names))
    qdot = robot.joint_velocities(kin.controlled_joints[nb:])
    return qdot if twist is None else np.concatenate([twist[_BASE_TWIST[kin.base_kind]], qdot])


def make_controller(program: Program, platform, kin: RobotKinematics, objects, *, solver: str,
                    wrench: Optional[Callable[[], np.ndarray]]) -> TaskController:
    """The controller of ``program`` on ``platform``: the platform's control defaults, its
    joints' velocity bounds (URDF limit x velocity scale; the base's QP box), and a force
    sensor at its hand joint when it has one, reading ``wrench()``."""
    sensor_frame = f"robot/{platform.ft_sensor_joint}" if platform.ft_sensor_joint else None
    return TaskController(program, kin, objects=objects,
                          defaults=PlatformDefaults(**dict(platform.control_defaults)), solver=solver,
                          qdot_limit=np.concatenate([kin.velocity_limits[:len(kin.base_dofs)],
                                                     [platform.velocity_limit(j) for j in platform.controlled_joints]]),
                          force_sensor=(sensor_frame, wrench) if sensor_frame and wrench is not None else None)


def check_program(controller: TaskController, program: Program, platform, published) -> None:
    """RunError when ``program`` cannot run on ``platform`` in this scene: what
    :meth:`TaskController.check` finds, or a monitored external value that the scene does
    not publish (``published``: the sensing's values)."""
    try:
        controller.check()
    except ProgramError as exc:
        raise RunError(f"the program cannot run on {platform.name} here:\n{exc}") from None
    for ext in (m for m in program.monitors.values() if m.type == "external"):
        if ext.variable != "state_time" and ext.variable not in published:
            raise RunError(f"monitor variable {ext.variable!r} is not published in this scene "
                           f"(published: state_time, {', '.join(sorted(published))})")


def run_loop(program: Program, platform, scene, sensing: Sensing, recorders: Sequence[Recorder],
             cfg: RunConfig, *, say: Callable[[str], None]) -> RunResult:
    """Run ``program`` in a built ``scene`` (see the module docstring)."""
    wall0 = time.perf_counter()
    world, robot = scene.world, scene.robot
    kin = kinematics_of(platform, robot)
    dt = 1.0 / cfg.control_rate

    def physics_steps(task: str) -> int:
        """Set the world's time step for ``task`` (its support's physics rate, rounded to a
        whole number of physics steps per control step); the number of steps."""
        rate = platform.physics_rate_for(program.tasks[task].support)
        n = max(1, round(rate * dt))
        world.set_time_step(dt / n)
        return n

    # Force measurement: the wrench that contacts apply to the hand (everything beyond the
    # wrist sensor joint), low-pass filtered, stands for the platform's own force sensing,
    # already compensated for the hand's weight.  Estimating it from PyBullet's velocity
    # motors was tried and is too noisy: their torque carries every velocity change.
    wrench_filter = LowPass(15.0, dt)
    sensor_frame = f"robot/{platform.ft_sensor_joint}" if platform.ft_sensor_joint else None
    controller = make_controller(program, platform, kin, sensing.frame, solver=cfg.solver,
                                 wrench=lambda: wrench_filter.y)
    joint_names = kin.joint_names

    def sense() -> np.ndarray:
        return sense_robot(kin, robot)

    sensing.update(0.0)
    published = dict(sensing.values)
    check_program(controller, program, platform, published)
    machine = StateMachine(program)
    budget = budget_of(program, cfg)
    faults: list[str] = []
    truncated = 0  # steps on which a lower priority level could not be solved
    step_times: list[float] = []
    t = 0.0
    controller.new_step(np.zeros(kin.n))
    sensing.start_state()
    controller.start_task(machine.task, t)
    physics_per_control = physics_steps(machine.task)
    for rec in recorders:
        rec.start(controller, program, dict(published, state_time=0.0))
    say(f"[{t:6.2f}s] start in {machine.state} (task {machine.task}) on {platform.name}, seed {scene.seed}")
    next_report = 2.0
    control_step = 0
    interrupted = False
    try:
        while not machine.finished and t < budget:
            qdot_meas = sense()
            if sensor_frame:
                wrench_filter(robot.contact_wrench_world())
            controller.new_step(qdot_meas)
            sensing.update(t)
            external = dict(sensing.values, state_time=machine.time_in_state(t))
            c0 = time.perf_counter()
            result = controller.step(t, dt, external=external)
            step_times.append(time.perf_counter() - c0)
            # the state machine acts on this instant's events before anything is commanded:
            # a new task starts at once, from the current measurements
            tr = machine.handle(t, result.events)
            if tr is not None:
                say(f"[{t:6.2f}s] {tr.source} -> {tr.target} on '{tr.event}'")
                if not machine.finished:
                    sensing.start_state()
                    controller.start_task(machine.task, t)
                    physics_per_control = physics_steps(machine.task)
                    external["state_time"] = 0.0
                    result = controller.step(t, dt, external=external)
            if result.fault:
                faults.append(f"t={t:.3f}s {machine.state}: {result.fault}")
            if result.truncated_at is not None:
                truncated += 1
            # a terminal state stops the robot (mimic joints follow in the simulation)
            robot.command(np.zeros(kin.n) if machine.finished else result.qdot, dt)
            step = LoopState(t, machine.state, machine, controller, result, external, machine.finished,
                             sensing.diagnostics())
            for rec in recorders:
                rec.record(step)
            if machine.finished:
                break  # the last row is the terminal state's first instant
            if t >= next_report:
                say(f"[{t:6.2f}s] {machine.state}: " + progress_values(program, machine.task, controller, external))
                next_report += 2.0
            world.step(physics_per_control)
            t += dt
            control_step += 1
    except (KeyboardInterrupt, Terminated):  # Ctrl-C, SIGTERM: stop here, keep what was recorded
        interrupted = True
        say(f"[{t:6.2f}s] interrupted in {machine.state}")
    if not machine.finished and not interrupted:  # the time budget is spent: a failure
        tr = machine.give_up(t, "budget")
        say(f"[{t:6.2f}s] {tr.source} -> {tr.target} on 'budget' (simulated time budget of {budget:.1f} s spent)")
    final_q = robot.joint_positions(joint_names)
    truth = SceneTruth(scene)
    truth.update(t)
    st = np.array(step_times) * 1e6
    return RunResult(
        success=machine.succeeded, final_state=machine.state, sim_time_s=round(t, 6),
        wall_time_s=round(time.perf_counter() - wall0, 3),
        transitions=[tr.as_dict() for tr in machine.transitions],
        q_final={n: float(v) for n, v in zip(joint_names, final_q)},
        trace_header=[], trace=[], scene_values=dict(truth.values()), faults=faults,
        truncated_steps=truncated, control_steps=control_step,
        step_time_us={"p50": float(np.percentile(st, 50)), "p95": float(np.percentile(st, 95))} if len(st) else {},
        interrupted=interrupted, budget_s=budget,
        scene={"placement": scene.placement, "anchor": [round(float(v), 6) for v in scene.anchor],
               "object_yaw": round(float(scene.object_yaw), 6)})


def simulate(program: Program, platform, models: Sequence, cfg: RunConfig, *, kinds: Sequence = (),
             sources: Sequence[Callable] = (), anchor_role: str = "HandlePoint", part: Optional[str] = None,
             room=None, progress: Optional[Callable[[str], None]] = None) -> RunResult:
    """Build the world and the scene (``models``: the task's objects, its own first; their
    kinds), run ``program`` on ``platform`` and record the trace (and the video with
    ``cfg.video``).  ``sources`` are factories ``f(scene, truth) -> Source`` added after the
    simulation's truth (later ones override earlier ones); ``room`` the room of an
    ``in_room`` placement (``sim.scene.RoomSetting``)."""
    from planner.recording import SlackRecorder, TraceRecorder, VideoRecorder
    from sim.articulated import UnbuildableObjectError
    from sim.scene import PlacementError, build_scene
    from sim.world import LoadError, NoDisplayError, World

    say = progress or (lambda msg: print(msg, file=sys.stderr, flush=True))
    try:
        # a run that nothing renders (no window, no video, no camera source) loads no visual
        # shapes: the physics is the same, and a meshed robot loads several times faster
        world = World(gui=cfg.gui, time_step=1.0 / platform.physics_rate,
                      visual_shapes=cfg.gui or cfg.video or bool(sources))
    except NoDisplayError as exc:
        raise RunError(str(exc)) from None
    try:
        try:
            scene = build_scene(world, platform, models, seed=cfg.seed, placement=cfg.placement,
                                anchor_role=anchor_role, kinds=kinds, part=part, room=room)
        except (PlacementError, UnbuildableObjectError, LoadError) as exc:
            raise RunError(str(exc)) from None
        if cfg.hide_object:
            scene.objects[models[0].scene_name].hide()
        sensing, all_sources = scene_sensing(program, scene, models, sources)
        trace, slacks = TraceRecorder(), SlackRecorder()
        recorders = [trace, slacks] + ([VideoRecorder(scene)] if cfg.video else [])
        result = run_loop(program, platform, scene, sensing, recorders, cfg, say=say)
        result.trace_header, result.trace = trace.header, trace.rows
        result.largest_slacks = slacks.finish()
        summaries = {s.name: s.summary() for s in all_sources if hasattr(s, "summary")}
        result.sensing = {name: summary for name, summary in summaries.items() if summary}
        if cfg.video:
            result.frames = recorders[-1].finish()
        return result
    finally:
        world.close()


def scene_sensing(program: Program, scene, models: Sequence, sources: Sequence[Callable] = ()) -> tuple:
    """(Sensing, its sources) of a run of ``program`` in ``scene``: the simulation's truth,
    the perception ``sources`` (factories ``f(scene, truth)``, later ones override earlier
    ones) and what the robot knows of the layout (:func:`map_sources`)."""
    truth = SceneTruth(scene)
    all_sources = [truth] + [make(scene, truth) for make in sources] + map_sources(
        program, scene, [m.scene_name for m in models], lambda alias: scene.robot.frame_pose(alias)[0])

    def root_pose(obj: str):
        body = scene.objects[obj]
        return body.link_pose(body.model.root)

    return Sensing(all_sources, scene.link_state, root_pose), all_sources


def map_sources(program: Program, scene, task_objects: Sequence[str],
                frame_position: Callable[[str], np.ndarray]) -> list:
    """The sources of what the robot knows of the scene's layout, when the program uses it:
    :class:`NearestObstacles` for ``obstacles/nearest_<k>`` frames, with as many faces as
    the program names (the objects the task acts on are not obstacles), around the base's
    corners (``frame_position(alias)``: robot/base_corner_1 to _4, else robot/base)."""
    inline = [ref for expr in program.expressions.values() for ref in (getattr(expr, "p1", None), getattr(expr, "p2", None))
              if ref is not None and not isinstance(ref, str)]
    wanted = {prim.object_frame for prim in [*program.primitives.values(), *inline]
              if prim.object_frame.startswith(OBSTACLE_FRAME_PREFIX)}
    if not wanted:
        return []
    ranks = []
    for frame in wanted:
        rank = frame[len(OBSTACLE_FRAME_PREFIX):]
        if not rank.isdigit() or int(rank) < 1:
            raise RunError(f"the program names the frame {frame!r}; obstacle frames are "
                           f"{OBSTACLE_FRAME_PREFIX}1, {OBSTACLE_FRAME_PREFIX}2, ... (the nearest first)")
        ranks.append(int(rank))
    if max(ranks) > 32:
        raise RunError(f"the program names {OBSTACLE_FRAME_PREFIX}{max(ranks)}; at most 32 obstacle faces are tracked")
    frames = scene.robot.description.frames
    corners = [f"base_corner_{i}" for i in range(1, 5) if f"base_corner_{i}" in frames] or ["base"]
    return [NearestObstacles(scene.obstacle_faces(exclude=task_objects),
                             lambda: np.array([frame_position(c) for c in corners]), count=max(ranks))]


def progress_values(program, task: str, controller, external: dict) -> str:
    """What the active task's monitors read, composites by their members: ``name=value, ...``.

    A monitor that reads nothing measurable yet says ``nan``; a task that waits on time only
    says how long it has been in its state.
    """
    seen: dict[str, str] = {}
    pending = list(program.tasks[task].monitors)
    while pending:
        m = program.monitors[pending.pop(0)]
        if m.type in ("all", "any"):
            pending.extend(m.monitors)
        elif m.type == "expression":
            seen.setdefault(m.expression, f"{controller.expression_value(m.expression).value:.4f}")
        elif m.variable != "state_time":
            seen.setdefault(m.variable, f"{float(external.get(m.variable, float('nan'))):.4g}")
    seen.setdefault("state_time", f"{external.get('state_time', 0.0):.1f}s")
    return ", ".join(f"{k}={v}" for k, v in seen.items())


def run_program(program: Program, cfg: RunConfig, *, progress: Optional[Callable[[str], None]] = None,
                kb=None) -> RunResult:
    """Run ``program`` on ``cfg.robot`` with ``cfg.object``, both from the knowledge base
    (default: the shipped one), with the platform's safety constraints added (as ``run
    --program`` does) but without a feasibility check (the command line asks first)."""
    from controller.language import ProgramError, program_from_data
    from knowledge.reasoner import Reasoner
    from ontology.kb import KnowledgeBase, KnowledgeBaseError
    from sim.articulated import UnbuildableObjectError
    from sim.platform import PlatformModel, PlatformModelError
    from sim.scene import kind_for

    kb = kb or KnowledgeBase.load()
    try:
        platform = PlatformModel.from_kb(kb, cfg.robot)
        kind = kind_for(kb, cfg.object)
        model = kind.model_from_kb(kb, cfg.object)
        data = Reasoner(kb).with_platform(program.model_dump(mode="json", exclude_unset=True), robot=cfg.robot)
        program = program_from_data(data)
    except (PlatformModelError, UnbuildableObjectError, KnowledgeBaseError, ProgramError) as exc:
        raise RunError(str(exc)) from None
    return simulate(program, platform.for_frames(program.frames()), [model], cfg, kinds=[kind], progress=progress)
