"""Run a task program in a simulated scene: the state machine over the task controller.

The loop, at the control rate: read the joints from the simulation, update the kinematics
and the force estimate, step the controller of the active task, command the joint
velocities, let the state machine act on the monitors' events, and record the trace.
The physics runs at its own (faster) rate between control instants.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from controller.behaviours import PlatformDefaults
from controller.controller import TaskController
from controller.forces import LowPass
from controller.kinematics import FrameAlias, RobotKinematics
from controller.language import FORCE_BEHAVIOURS, JointExpression, Program, ProgramError
from planner.state_machine import StateMachine

SCENES = ("drawer",)


class RunError(ValueError):
    """Bad input for a run (unknown scene or robot, program that cannot run here)."""


@dataclass
class RunConfig:
    scene: str = "drawer"
    robot: str = "panda"
    seed: int = 0
    gui: bool = False
    video: bool = False
    solver: str = "daqp"
    control_rate: float = 120.0  # [Hz]
    # the object acted on: its simulation model (default: the shipped chest of drawers) and
    # its name in the program's frames
    chest_model: object = None
    scene_name: str = "chest"
    max_sim_time: float | None = None  # [s]; default: the sum of the state timeouts


@dataclass
class RunResult:
    success: bool
    final_state: str
    sim_time_s: float
    wall_time_s: float
    transitions: list[dict]
    q_final: dict[str, float]
    trace_header: list[str]
    trace: list[list]
    scene_values: dict[str, float]
    faults: list[str] = field(default_factory=list)
    truncated_steps: int = 0
    control_steps: int = 0
    step_time_us: dict[str, float] = field(default_factory=dict)
    frames: list[np.ndarray] = field(default_factory=list)


def _build_scene(cfg: RunConfig, world):
    from sim.robots import robot_description
    from sim.scene import build_drawer_scene

    if cfg.scene not in SCENES:
        raise RunError(f"unknown scene {cfg.scene!r} (known: {', '.join(SCENES)})")
    try:
        desc = robot_description(cfg.robot)
    except ValueError as exc:
        raise RunError(str(exc)) from None
    return desc, build_drawer_scene(world, desc, seed=cfg.seed, chest_model=cfg.chest_model,
                                    scene_name=cfg.scene_name)


def _trace_columns(program: Program) -> tuple[list[str], list[str]]:
    exprs = [n for n, e in program.expressions.items()
             if not (isinstance(e, JointExpression) and e.joint == "*")]
    return exprs, list(program.monitors)


def _star_constraints(program: Program) -> set[str]:
    return {c for c, spec in program.constraints.items()
            if isinstance(program.expressions[spec.expression], JointExpression)
            and program.expressions[spec.expression].joint == "*"}


def run_program(program: Program, cfg: RunConfig, *, progress: Callable[[str], None] | None = None) -> RunResult:
    """Simulate ``program`` on ``cfg.robot`` in ``cfg.scene``; raises RunError on bad input."""
    from sim.world import NoDisplayError, World

    say = progress or (lambda msg: print(msg, file=sys.stderr, flush=True))
    wall0 = time.perf_counter()
    try:
        world = World(gui=cfg.gui)
    except NoDisplayError as exc:
        raise RunError(str(exc)) from None
    try:
        desc, scene = _build_scene(cfg, world)
        robot = scene.robot
        kin = RobotKinematics(desc.urdf_path(), controlled_joints=desc.controlled_joints, mimic=desc.mimic,
                              aliases={k: FrameAlias(*v) for k, v in desc.frames.items()},
                              base_position=robot.base_position, base_yaw=robot.base_yaw)
        physics_per_control = max(1, round(1.0 / (cfg.control_rate * world.time_step)))
        dt = physics_per_control * world.time_step
        # Force measurement: the wrench that contacts apply to the hand (everything beyond
        # the wrist sensor joint), low-pass filtered, stands for the platform's own force
        # sensing (an F/T sensor, or the external wrench a robot estimates from its joint
        # torques), already compensated for the hand's weight.  Joint-torque based
        # estimation from PyBullet's velocity motors was tried and is too noisy: their
        # torque carries the impulse of every velocity change.
        wrench_filter = LowPass(15.0, dt)
        # pinocchio names the frame of a fixed joint after the joint
        sensor_frame = f"robot/{desc.ft_sensor_joint}" if desc.ft_sensor_joint else None

        def objects(name: str):
            obj, _, link = name.partition("/")
            return scene.object_link_state(obj, link)

        controller = TaskController(program, kin, objects=objects,
                                    defaults=PlatformDefaults(**dict(desc.control_defaults)),
                                    solver=cfg.solver,
                                    qdot_limit=np.array([desc.velocity_limit(j) for j in kin.controlled_joints]),
                                    force_sensor=(sensor_frame, lambda: wrench_filter.y) if sensor_frame else None)
        all_joints = kin.joint_names
        q_all = robot.joint_positions(all_joints)
        kin.set_ordered_positions(all_joints, q_all)
        try:
            controller.check()
        except ProgramError as exc:
            raise RunError(f"the program cannot run on {cfg.robot} in the {cfg.scene} scene:\n{exc}") from None
        published = scene.published_values()
        machine = StateMachine(program)
        for ext in (m for m in program.monitors.values() if m.type == "external"):
            if ext.variable != "state_time" and ext.variable not in published:
                raise RunError(f"monitor variable {ext.variable!r} is not published by the {cfg.scene} scene "
                               f"(published: state_time, {', '.join(sorted(published))})")

        max_time = cfg.max_sim_time or sum(s.timeout for s in program.states.values()) + 1.0
        expr_cols, mon_cols = _trace_columns(program)
        star = _star_constraints(program)
        constraint_cols = [c for c in program.constraints if c not in star]
        force_cols = [c for c, spec in program.constraints.items()
                      if spec.behaviour in FORCE_BEHAVIOURS and c not in star]
        monitor_of = {name: controller.monitor_runtime(name) for name in mon_cols}
        header = (["t", "state"] + expr_cols + [f"monitor.{m}" for m in mon_cols]
                  + [f"setpoint.{c}" for c in constraint_cols] + [f"force.{c}" for c in force_cols]
                  + [f"scene.{k}" for k in sorted(published)] + ["qp.primary_residual", "qp.auxiliary_residual"])
        trace: list[list] = []
        faults: list[str] = []
        truncated = 0  # steps on which a lower priority level could not be solved
        step_times: list[float] = []
        frames: list[np.ndarray] = []
        video_every = max(1, round(0.1 / dt))

        controlled = kin.controlled_joints
        t = 0.0
        controller.new_step(np.zeros(kin.n))
        controller.start_task(machine.task, t)
        say(f"[{t:6.2f}s] start in {machine.state} (task {machine.task}) on {cfg.robot}, seed {cfg.seed}")
        next_report = 2.0
        control_step = 0
        while not machine.finished and t < max_time:
            q_all = robot.joint_positions(all_joints)
            kin.set_ordered_positions(all_joints, q_all)
            if sensor_frame:
                wrench_filter(robot.contact_wrench_world())
            qdot_meas = robot.joint_velocities(controlled)
            controller.new_step(qdot_meas)
            published = scene.published_values()
            external = dict(published, state_time=machine.time_in_state(t))
            c0 = time.perf_counter()
            result = controller.step(t, dt, external=external)
            step_times.append(time.perf_counter() - c0)
            # the state machine acts on this instant's events before anything is commanded:
            # a new task starts at once, from the current measurements
            tr = machine.handle(t, result.events)
            if tr is not None:
                say(f"[{t:6.2f}s] {tr.source} -> {tr.target} on '{tr.event}'")
                if not machine.finished:
                    controller.start_task(machine.task, t)
                    external["state_time"] = 0.0
                    result = controller.step(t, dt, external=external)
            if result.fault:
                faults.append(f"t={t:.3f}s {machine.state}: {result.fault}")
            if result.truncated_at is not None:
                truncated += 1
            # mimic joints follow in the sim; a terminal state stops the robot
            robot.command_velocities(controlled, np.zeros(kin.n) if machine.finished else result.qdot)

            # trace row (values of every expression of the program, monitored values, set-points)
            row = [round(t, 6), machine.state]
            for name in expr_cols:
                row.append(controller.expression_value(name).value)
            for name in mon_cols:
                row.append(controller.monitored_value(monitor_of[name], external))
            for c in constraint_cols:
                row.append(controller.last_setpoints.get(c, math.nan))
            task = program.tasks[machine.task] if not machine.finished else None
            active = set(task.primary + task.safety + task.auxiliary) if task else set()
            for c in force_cols:
                row.append(controller.expression_force(program.constraints[c].expression) if c in active else math.nan)
            row.extend(published[k] for k in sorted(published))
            row.extend((result.residuals.get("primary", math.nan), result.residuals.get("auxiliary", math.nan)))
            trace.append(row)

            if cfg.video and control_step % video_every == 0:
                frames.append(scene.render(world))
            if machine.finished:
                break  # the last row is the terminal state's first instant

            if t >= next_report and not machine.finished:
                say(f"[{t:6.2f}s] {machine.state}: " + ", ".join(
                    f"{m.expression}={controller.expression_value(m.expression).value:.4f}"
                    for m in (program.monitors[n] for n in program.tasks[machine.task].monitors)
                    if m.type == "expression"))
                next_report += 2.0
            world.step(physics_per_control)
            t += dt
            control_step += 1

        if not machine.finished:  # ran out of simulated time: count it as the state's timeout
            tr = machine.expire(t)
            say(f"[{t:6.2f}s] {tr.source} -> {tr.target} on 'timeout' (simulated time budget of {max_time:.1f} s spent)")
        final_q = robot.joint_positions(all_joints)
        scene_values = scene.published_values()
        if cfg.video:
            frames.append(scene.render(world))
        st = np.array(step_times) * 1e6
        return RunResult(
            success=machine.succeeded, final_state=machine.state, sim_time_s=round(t, 6),
            wall_time_s=round(time.perf_counter() - wall0, 3),
            transitions=[tr.as_dict() for tr in machine.transitions],
            q_final={n: float(v) for n, v in zip(all_joints, final_q)},
            trace_header=header, trace=trace, scene_values=scene_values, faults=faults,
            truncated_steps=truncated, control_steps=control_step,
            step_time_us={"p50": float(np.percentile(st, 50)), "p95": float(np.percentile(st, 95))} if len(st) else {},
            frames=frames)
    finally:
        world.close()
