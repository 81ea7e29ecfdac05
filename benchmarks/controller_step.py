"""Controller step benchmark: robohow's hierarchical QP step vs Pink, both back ends.

(a) a single-level 6-D pose task on panda: our step (kinematics, six scalar expressions,
    joint limits, QP) against Pink's ``solve_ik`` with daqp on the same targets and
    configurations (Pink's Configuration update counted too) -> ratio ours / Pink;
(b) the drawer S.1 step (task ``approach``) of the program the knowledge base emits for
    panda;
(c) step time against the number of constraints (10, 20, 50, 100) and the robot size
    (panda, tiago, romeo);
(d) the S.1 step of the emitted ``open_drawer`` program on talos: the balance template at
    the safety level (soles held, CoM in the shrunk support polygon, pelvis limits) with
    the hand reaching for the handle;
(e) tiago with ``placement=far``: a navigate task (base and arm in one QP) and the near
    ``approach``;
(f) the kinematics update of fixed (panda), planar (tiago, pr2) and floating (talos) bases:
    base pose and joints, then also every robot frame (pose and Jacobian, the CoM's) that
    the platform's drawer program reads.

(b), (d) and (e) run in the real scene (``sim.scene.build_scene``, seed 0): the robot's home
posture, base pose and the object frames are read from it once, then the step runs closed
loop on a perfect robot (``RobotKinematics.integrate``) from there, as ``planner.runner``
builds and steps it, so that the step sees the states the task goes through.  Timed:
everything inside the step (base pose and joints into the kinematics, expressions and
Jacobians, behaviours, QP build and solve, monitors).  Each measurement is repeated
(``--repeats``); p50 / p95 [µs] are the medians over the repeats (the machine is shared).
``--json`` prints one JSON document.

    .venv/bin/python benchmarks/controller_step.py --json
"""
from __future__ import annotations

import argparse
import functools
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from report_output import finish  # noqa: E402  (benchmarks/, the script's own folder)

import example_robot_data as erd  # noqa: E402
import pinocchio as pin  # noqa: E402

from controller.behaviours import PlatformDefaults  # noqa: E402
from controller.controller import TaskController  # noqa: E402
from controller.kinematics import FrameAlias, RobotKinematics  # noqa: E402
from controller.language import program_from_data  # noqa: E402

if TYPE_CHECKING:
    from sim.platform import PlatformModel

SOLVERS = ("daqp", "osqp")
TASK = "open_drawer"
SEED = 0  # the scene's seed (object yaw and handle position in the reach region)
CONTROL_RATE = 120.0  # [Hz], planner.runner.RunConfig's


def percentiles(runs_s: list[list[float]], faults: int | None = None) -> dict:
    """p50 / p95 [µs]: the median over the repeats of each repeat's percentile."""
    p50s = [float(np.percentile(np.asarray(r) * 1e6, 50)) for r in runs_s]
    p95s = [float(np.percentile(np.asarray(r) * 1e6, 95)) for r in runs_s]
    out = {"p50_us": round(float(np.median(p50s)), 1), "p95_us": round(float(np.median(p95s)), 1),
           "n": sum(len(r) for r in runs_s), "runs_p50_us": [round(v, 1) for v in p50s]}
    if faults is not None:
        out["failed_solves"] = faults
    return out


def ours(*args, repeats: int = 1, **kwargs) -> dict:
    """time_our_step ``repeats`` times, summarised with the count of failed solves."""
    runs, faults = [], 0
    for _ in range(repeats):
        runs.append(time_our_step(*args, **kwargs))
        faults += time_our_step.last_faults
    return percentiles(runs, faults)


def _point(frame, xyz=(0, 0, 0)):
    return {"object_frame": frame, "entity": {"type": "point", "x": xyz[0], "y": xyz[1], "z": xyz[2]}}


def _versor(frame, xyz):
    return {"object_frame": frame, "entity": {"type": "versor", "x": xyz[0], "y": xyz[1], "z": xyz[2]}}


def _line(frame, direction):
    return {"object_frame": frame, "entity": {"type": "line", "origin": [0, 0, 0], "direction": list(direction)}}


AXES = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}


def pose_program(*, extra_rows: int = 0, limits: bool = True) -> dict:
    """A 6-D pose task in the task language: three projections of the tool point on the
    target's axes (→ 0) and three angles tool-x/target-y, tool-y/target-z, tool-z/target-x
    (→ π/2, where the angle is smooth).  ``extra_rows`` adds point–plane rows on random
    links (for the scaling benchmark)."""
    prims = {"tool_point": _point("robot/tool")}
    exprs, cons = {}, {}
    for a, d in AXES.items():
        prims[f"target_{a}_line"] = _line("target/pose", d)
        prims[f"target_{a}"] = _versor("target/pose", d)
        prims[f"tool_{a}"] = _versor("robot/tool", d)
        exprs[f"pos_{a}"] = {"type": "point_on_line_projection", "p1": f"target_{a}_line", "p2": "tool_point"}
        cons[f"pos_{a}"] = {"expression": f"pos_{a}", "behaviour": "positioning", "target": 0.0, "specification": 10.0}
    for a, b in (("x", "y"), ("y", "z"), ("z", "x")):
        exprs[f"rot_{a}{b}"] = {"type": "versor_versor_angle", "p1": f"tool_{a}", "p2": f"target_{b}"}
        cons[f"rot_{a}{b}"] = {"expression": f"rot_{a}{b}", "behaviour": "positioning", "target": float(np.pi / 2),
                               "specification": 10.0}
    primary = list(cons)
    exprs["joints"] = {"type": "joint", "joint": "*"}
    cons["joint_limits"] = {"expression": "joints", "behaviour": "position_limit", "lower": "limit", "upper": "limit"}
    rng = np.random.default_rng(0)
    for i in range(extra_rows):
        link = ["robot/tool", "robot/elbow", "robot/wrist"][i % 3]
        prims[f"x{i}_p"] = _point(link, tuple(rng.normal(scale=0.05, size=3)))
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        prims[f"x{i}_plane"] = {"object_frame": "target/pose",
                                "entity": {"type": "plane", "origin": list(rng.normal(scale=0.3, size=3)),
                                           "normal": list(normal)}}
        exprs[f"x{i}"] = {"type": "point_plane_distance", "p1": f"x{i}_plane", "p2": f"x{i}_p"}
        cons[f"x{i}"] = {"expression": f"x{i}", "behaviour": "positioning", "target": 0.0, "weight": 0.01}
        primary.append(f"x{i}")
    return {"robohow": 1, "name": "pose", "primitives": prims, "expressions": exprs, "constraints": cons,
            "monitors": {}, "tasks": {"pose": {"safety": ["joint_limits"] if limits else [], "primary": primary}},
            "states": {"s": {"task": "pose", "timeout": 1.0, "transitions": {"timeout": "done"}}},
            "initial": "s", "success": ["done"], "failure": ["failed"]}


ROBOT_SETUPS = {
    # name: (example-robot-data key, controlled joints, tool link, elbow link, wrist link)
    "panda": ("panda", [f"panda_joint{i}" for i in range(1, 8)], "panda_hand_tcp", "panda_link4", "panda_link6"),
    "tiago": ("tiago", ["torso_lift_joint"] + [f"arm_{i}_joint" for i in range(1, 8)], "arm_tool_link",
              "arm_4_link", "arm_6_link"),
    "romeo": ("romeo", ["LShoulderPitch", "LShoulderYaw", "LElbowRoll", "LElbowYaw", "LWristRoll", "LWristYaw",
                        "LWristPitch", "RShoulderPitch", "RShoulderYaw", "RElbowRoll", "RElbowYaw", "RWristRoll",
                        "RWristYaw", "RWristPitch", "TrunkYaw", "NeckYaw", "NeckPitch", "HeadPitch", "HeadRoll",
                        "LHipYaw", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch", "LAnkleRoll",
                        "RHipRoll", "RHipPitch", "RKneePitch", "RAnklePitch", "RAnkleRoll"],
              "l_wrist", "LElbowYawLink", "LWristRollLink"),
}


def _kinematics(robot: str, *, all_joints: bool = False) -> RobotKinematics:
    key, joints, tool, elbow, wrist = ROBOT_SETUPS[robot]
    urdf = erd.load(key).urdf
    kin = RobotKinematics(urdf, controlled_joints=joints,
                          aliases={"tool": FrameAlias(tool), "elbow": FrameAlias(elbow), "wrist": FrameAlias(wrist)})
    if all_joints:  # every 1-dof joint of the robot is a variable (robot-size scaling)
        kin = RobotKinematics(urdf, controlled_joints=kin.joint_names,
                              aliases={"tool": FrameAlias(tool), "elbow": FrameAlias(elbow), "wrist": FrameAlias(wrist)})
    return kin


def _random_configs(kin: RobotKinematics, count: int, rng) -> list[np.ndarray]:
    lo = np.where(np.isfinite(kin.lower_limits), kin.lower_limits, -np.pi)
    hi = np.where(np.isfinite(kin.upper_limits), kin.upper_limits, np.pi)
    return [lo + (hi - lo) * (0.25 + 0.5 * rng.random(kin.n)) for _ in range(count)]


def _target_near(kin: RobotKinematics, q, rng):
    kin.set_ordered_positions(kin.controlled_joints, q)
    T = kin.data.oMf[kin.frame_id("robot/tool")]
    rot = pin.exp3(rng.normal(scale=0.1, size=3))
    return T.translation + rng.normal(scale=0.05, size=3), T.rotation @ rot


def time_our_step(kin, program, configs, targets, solver, *, task="pose", objects=None, reps=1):
    pose = {}

    def objects_default(name):
        return pose["p"], pose["R"], np.zeros(3), np.zeros(3)

    tc = TaskController(program, kin, objects=objects or objects_default, solver=solver,
                        defaults=PlatformDefaults(), force_sensor=("robot/tool", lambda: np.zeros(6)))
    names = kin.controlled_joints
    samples = []
    faults = 0
    # steady state: the task is started once, as in a control loop that runs one state
    pose["p"], pose["R"] = targets[0]
    kin.set_ordered_positions(names, configs[0])
    tc.new_step()
    tc.start_task(task, 0.0)
    for _ in range(reps):
        for q, (p, R) in zip(configs, targets):
            pose["p"], pose["R"] = p, R
            t0 = time.perf_counter()
            kin.set_ordered_positions(names, q)  # the step's kinematics
            tc.new_step()
            res = tc.step(0.01, 0.01)
            samples.append(time.perf_counter() - t0)
            faults += res.fault is not None
    time_our_step.last_faults = faults  # solves that failed (zero velocity commanded)
    return samples


def time_pink(configs, targets):
    import pink
    from pink.tasks import FrameTask

    robot = erd.load("panda")
    model = robot.model
    data = model.createData()
    task = FrameTask("panda_hand_tcp", position_cost=1.0, orientation_cost=1.0)
    samples = []
    q_full = pin.neutral(model)
    for q, (p, R) in zip(configs, targets):
        q_full[:7] = q
        task.set_target(pin.SE3(R, p))
        t0 = time.perf_counter()
        configuration = pink.Configuration(model, data, q_full)
        pink.solve_ik(configuration, [task], 0.01, solver="daqp")
        samples.append(time.perf_counter() - t0)
    return samples


def bench_pose_vs_pink(n: int, rng, repeats: int) -> dict:
    kin = _kinematics("panda")
    configs = _random_configs(kin, n, rng)
    targets = [_target_near(kin, q, rng) for q in configs]
    program = program_from_data(pose_program())
    pink_runs, our_runs, faults = [], {s: [] for s in SOLVERS}, {s: 0 for s in SOLVERS}
    for _ in range(repeats):  # interleaved, so that both see the same load of the machine
        pink_runs.append(time_pink(configs, targets))
        for solver in SOLVERS:
            our_runs[solver].append(time_our_step(kin, program, configs, targets, solver))
            faults[solver] += time_our_step.last_faults
    out = {"pink_daqp": percentiles(pink_runs)}
    for solver in SOLVERS:
        out[f"robohow_{solver}"] = percentiles(our_runs[solver], faults[solver])
        out[f"ratio_{solver}_vs_pink_p50"] = round(out[f"robohow_{solver}"]["p50_us"] / out["pink_daqp"]["p50_us"], 3)
    return out


# ------------------------------------------------------------------ platforms from the KB
@dataclass(frozen=True)
class Snapshot:
    """What a run's controller starts from, read once from the built scene: the platform,
    the program, the base pose, every movable joint (by URDF name), the object frames the
    program names and the values the scene publishes (for the monitors)."""

    platform: PlatformModel
    program_data: dict
    base_position: np.ndarray
    base_rotation: np.ndarray
    joints: dict
    objects: dict
    external: dict


@functools.lru_cache(maxsize=1)
def _knowledge():
    """The shipped knowledge base and its rules, loaded once (HermiT's results cached)."""
    from knowledge.reasoner import Reasoner
    from ontology.kb import KnowledgeBase

    kb = KnowledgeBase.load()
    return kb, Reasoner(kb)


def program_data(robot: str, placement: str = "near", *, check: bool = True) -> dict:
    """The ``open_drawer`` program the knowledge base emits for ``robot`` (its safety
    templates merged in)."""
    return _knowledge()[1].spec(TASK, robot=robot, placement=placement, check=check)


def scene_snapshot(robot: str, placement: str = "near") -> Snapshot:
    """Build the task's scene (PyBullet, headless) as ``planner.runner.simulate`` does and
    read the controller's starting point from it."""
    from sim.platform import PlatformModel
    from sim.scene import build_scene, kind_for
    from sim.world import World

    from planner.runner import scene_sensing

    kb, reasoner = _knowledge()
    data = program_data(robot, placement)
    platform = PlatformModel.from_kb(kb, robot).for_frames(program_from_data(data).frames())
    obj = reasoner.default_object(TASK)
    kind = kind_for(kb, obj)
    model = kind.model_from_kb(kb, obj)
    world = World()
    try:
        scene = build_scene(world, platform, [model], seed=SEED, placement=placement, kinds=[kind])
        P, R, _ = scene.robot.base_state()
        movable = list(scene.robot.movable_joints)
        joints = dict(zip(movable, scene.robot.joint_positions(movable).tolist()))
        frames = {prim["object_frame"] for prim in data["primitives"].values()}
        # the frames as the run's sensing gives them: the objects' links, and what the
        # sources publish (a far program's obstacles/nearest_<k> faces)
        sensing, _ = scene_sensing(program_from_data(data), scene, [model])
        sensing.update(0.0)
        objects = {f: tuple(np.array(v, float) for v in sensing.frame(f))
                   for f in sorted(frames) if f != "world" and not f.startswith("robot/")}
        external = {**scene.object_values(), **scene.robot_signals()}
    finally:
        world.close()
    return Snapshot(platform, data, np.asarray(P, float), np.asarray(R, float), joints, objects, external)


def platform_kinematics(snap: Snapshot) -> RobotKinematics:
    """The controller's kinematics, as ``planner.runner.run_loop`` builds it."""
    from planner.runner import make_kinematics

    R = snap.base_rotation
    return make_kinematics(snap.platform, snap.base_position, math.atan2(R[1, 0], R[0, 0]))


def platform_controller(snap: Snapshot, kin: RobotKinematics, solver: str) -> TaskController:
    """The run's controller (``planner.runner.make_controller``); the objects stand where the
    scene put them, the wrist reads no wrench."""
    from planner.runner import make_controller

    zero_wrench = np.zeros(6)
    return make_controller(program_from_data(snap.program_data), snap.platform, kin, snap.objects.__getitem__,
                           solver=solver, wrench=lambda: zero_wrench)


def time_closed_loop(snap: Snapshot, task: str, solver: str, steps: int) -> tuple[list[float], dict]:
    """``steps`` control steps of ``task`` from the scene's starting point, the robot
    following each command exactly; returns the step times [s] and what the run did."""
    kin = platform_kinematics(snap)
    names = kin.joint_names
    nb = len(kin.base_dofs)
    tc = platform_controller(snap, kin, solver)
    P, R = snap.base_position, snap.base_rotation
    q = np.array([snap.joints[j] for j in names])
    if nb:
        kin.set_base_pose(P, R, refresh=False)
    kin.set_ordered_positions(names, q)
    tc.check()
    dt = 1.0 / CONTROL_RATE
    qdot = np.zeros(kin.n)
    tc.new_step(qdot)
    tc.start_task(task, 0.0)
    samples, faults, truncated, events = [], 0, 0, set()
    for i in range(steps):
        t = i * dt
        external = dict(snap.external, state_time=t)
        t0 = time.perf_counter()
        if nb:  # planner.runner.run_loop's sense(): base pose and joints, one forward pass
            kin.set_base_pose(P, R, refresh=False)
        kin.set_ordered_positions(names, q)
        tc.new_step(qdot)
        res = tc.step(t, dt, external=external)
        samples.append(time.perf_counter() - t0)
        faults += res.fault is not None
        truncated += res.truncated_at is not None
        events.update(res.events)
        qdot = res.qdot
        kin.integrate(qdot, dt)  # the perfect robot (untimed)
        if nb:
            P, R = kin.base_pose()
        positions = kin.joint_positions()
        q = np.array([positions[j] for j in names])
    info = {"failed_solves": faults, "truncated_steps": truncated, "events": sorted(events),
            "levels": {lv: int(A.shape[0]) for lv, (A, *_rest) in tc._level_buffers.items()},
            "variables": kin.n}
    return samples, info


def bench_task(snap: Snapshot, task: str, steps: int, repeats: int) -> dict:
    """A task's closed-loop step with both back ends."""
    out = {}
    for solver in SOLVERS:
        runs, faults, info = [], 0, {}
        for _ in range(repeats):
            samples, info = time_closed_loop(snap, task, solver, steps)
            runs.append(samples)
            faults += info["failed_solves"]
        out[solver] = {**percentiles(runs, faults), "truncated_steps": info["truncated_steps"],
                       "events": info["events"]}
    out["variables"], out["rows_by_level"] = info["variables"], info["levels"]
    return out


def bench_drawer_s1(n: int, repeats: int) -> dict:
    """(b) S.1 of the drawer program the KB emits for panda (three levels)."""
    return bench_task(scene_snapshot("panda"), "approach", n, repeats)


def bench_talos(n: int, repeats: int) -> dict:
    """(d) talos reaching for the handle in its reach region while balancing (S.1)."""
    snap = scene_snapshot("talos")
    return {"approach": bench_task(snap, "approach", n, repeats)}


def navigate_task(data: dict) -> str:
    """The far program's task that drives the base to the handle with the arm in the same QP:
    the one whose state leads to the ``approach`` state."""
    approach = next(name for name, s in data["states"].items() if s["task"] == "approach")
    return next(s["task"] for s in data["states"].values() if approach in s["transitions"].values())


def bench_tiago(n: int, repeats: int) -> dict:
    """(e) tiago: the far program's navigate task (base and arm) and the near approach."""
    far = scene_snapshot("tiago", "far")
    nav = navigate_task(far.program_data)
    return {"navigate": {"task": nav, **bench_task(far, nav, n, repeats)},
            "approach": bench_task(scene_snapshot("tiago", "near"), "approach", n, repeats)}


def bench_kinematics(n: int, rng, repeats: int) -> dict:
    """(f) the kinematics update per step: base pose and joints (``planner.runner``'s
    sense(): one forward pass with the joint Jacobians), then with the pose and Jacobian of
    every robot frame the platform's drawer program reads (``robot/com``: the CoM
    Jacobian), on configurations around the home posture."""
    from planner.runner import make_kinematics
    from sim.platform import PlatformModel

    kb = _knowledge()[0]
    out = {}
    for robot in ("panda", "tiago", "pr2", "talos"):
        data = program_data(robot, check=False)
        platform = PlatformModel.from_kb(kb, robot).for_frames(program_from_data(data).frames())
        kin = make_kinematics(platform, (0.0, 0.0, 0.0), 0.0)
        frames = sorted({p["object_frame"] for p in data["primitives"].values()
                         if p["object_frame"].startswith("robot/")})
        names = kin.joint_names
        nb = len(kin.base_dofs)
        home = np.array([platform.home.get(j, 0.0) for j in names])
        driven = np.isin(names, platform.controlled_joints)
        configs = [home + driven * rng.normal(scale=0.1, size=len(names)) for _ in range(n)]
        bases = [(np.array([*rng.normal(scale=0.5, size=2), 0.0]),
                  pin.rpy.rpyToMatrix(*(rng.normal(scale=0.02, size=2) if platform.base_kind == "floating"
                                        else np.zeros(2)), float(rng.uniform(-np.pi, np.pi))))
                 for _ in range(n)]
        update_runs, frame_runs = [], []
        for _ in range(repeats):
            for with_frames, runs in ((False, update_runs), (True, frame_runs)):
                samples = []
                for q, (P, R) in zip(configs, bases):
                    t0 = time.perf_counter()
                    if nb:
                        kin.set_base_pose(P, R, refresh=False)
                    kin.set_ordered_positions(names, q)
                    if with_frames:
                        for f in frames:
                            kin.frame_state(f)
                    samples.append(time.perf_counter() - t0)
                runs.append(samples)
        out[robot] = {"base": platform.base_kind, "nq": int(kin.model.nq), "nv": int(kin.model.nv),
                      "variables": kin.n, "joints_set": len(names), "frames": frames,
                      "update": percentiles(update_runs), "update_and_frames": percentiles(frame_runs)}
    return out


def bench_scaling(n: int, rng, repeats: int) -> dict:
    out = {"constraints": {}, "robots": {}}
    kin = _kinematics("panda")
    configs = _random_configs(kin, n, rng)
    targets = [_target_near(kin, q, rng) for q in configs]
    for rows in (10, 20, 50, 100):
        program = program_from_data(pose_program(extra_rows=rows - 6))
        out["constraints"][str(rows)] = {s: ours(kin, program, configs, targets, s, repeats=repeats)
                                         for s in SOLVERS}
    program = program_from_data(pose_program(extra_rows=4))
    for robot in ("panda", "tiago", "romeo"):
        kin_r = _kinematics(robot, all_joints=True)
        configs_r = _random_configs(kin_r, n, rng)
        targets_r = [_target_near(kin_r, q, rng) for q in configs_r]
        out["robots"][robot] = {"dof": kin_r.n, **{s: ours(kin_r, program, configs_r, targets_r, s, repeats=repeats)
                                                   for s in SOLVERS}}
    return out


def _target(measured: float, limit: float, what: str = "p50 µs, daqp", pink_p50: float | None = None) -> dict:
    out = {"target": f"<= {limit:g} ({what})", "measured": measured, "met": measured <= limit}
    if pink_p50:  # the machine's speed in this run: Pink's p50 on (a), for comparing runs across machines
        out["measured_over_pink_p50"] = round(measured / pink_p50, 3)
    return out


def _targets(report: dict) -> dict:
    """Each target of the issues with the measured figure and whether it is met (daqp, the
    default back end)."""
    rows = report["scaling"]["constraints"]
    pink = report["pose_vs_pink"]["pink_daqp"]["p50_us"]
    out = {"pose_ratio_p50": _target(report["pose_vs_pink"]["ratio_daqp_vs_pink_p50"], 0.7, "ours / Pink, p50"),
           "drawer_s1_p50_us": _target(report["drawer_s1"]["daqp"]["p50_us"], 150, pink_p50=pink),
           "talos_s1_p50_us": _target(report["talos"]["approach"]["daqp"]["p50_us"], 400, pink_p50=pink),
           "tiago_navigate_p50_us": _target(report["tiago"]["navigate"]["daqp"]["p50_us"], 200, pink_p50=pink),
           "tiago_approach_p50_us": _target(report["tiago"]["approach"]["daqp"]["p50_us"], 200, pink_p50=pink)}
    for solver in SOLVERS:
        # linear or better: 10x the constraints costs at most ~10x the time
        growth = rows["100"][solver]["p50_us"] / rows["10"][solver]["p50_us"]
        out[f"constraint_scaling_{solver}"] = {"target": "10 -> 100 constraints: <= 10x", "measured": round(growth, 2),
                                               "met": growth <= 10.0}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    ap.add_argument("--samples", type=int, default=400, help="steps or configurations per measurement (default 400)")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of each measurement (default 3; medians reported)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    n, r = args.samples, args.repeats
    report = {"benchmark": "controller_step", "samples": n, "repeats": r,
              "load_average_1min_at_start": round(os.getloadavg()[0], 2), "cpus": os.cpu_count()}
    steps = [("pose_vs_pink", lambda: bench_pose_vs_pink(n, rng, r)), ("drawer_s1", lambda: bench_drawer_s1(n, r)),
             ("talos", lambda: bench_talos(n, r)), ("tiago", lambda: bench_tiago(n, r)),
             ("kinematics", lambda: bench_kinematics(n, rng, r)), ("scaling", lambda: bench_scaling(n, rng, r))]
    for name, fn in steps:
        print(f"[bench] {name} ...", file=sys.stderr, flush=True)
        report[name] = fn()
    report["targets"] = _targets(report)
    return finish(report, t0, as_json=args.json)


if __name__ == "__main__":
    sys.exit(main())
