"""Controller step benchmark: robohow's hierarchical QP step vs Pink, both back ends.

(a) a single-level 6-D pose task on panda: our step (kinematics, six scalar expressions,
    joint limits, QP) against Pink's ``solve_ik`` with daqp on the same targets and
    configurations (Pink's Configuration update counted too) -> ratio ours / Pink;
(b) the full three-level drawer S.1 step (shipped drawer program, task ``approach``);
(c) step time against the number of constraints (10, 20, 50, 100) and the robot size
    (panda, tiago, romeo).

Everything inside the step is timed: kinematics, expressions and Jacobians, behaviours,
QP build and solve.  Prints p50 / p95 in µs; ``--json`` prints one JSON document.

    .venv/bin/python benchmarks/controller_step.py --json
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import example_robot_data as erd  # noqa: E402
import pinocchio as pin  # noqa: E402

from controller.behaviours import PlatformDefaults  # noqa: E402
from controller.controller import TaskController  # noqa: E402
from controller.kinematics import FrameAlias, RobotKinematics  # noqa: E402
from controller.language import load_program, program_from_data  # noqa: E402

SOLVERS = ("daqp", "osqp")


def percentiles(samples_s: list[float], faults: int | None = None) -> dict:
    us = np.asarray(samples_s) * 1e6
    out = {"p50_us": round(float(np.percentile(us, 50)), 1), "p95_us": round(float(np.percentile(us, 95)), 1),
           "n": len(us)}
    if faults is not None:
        out["failed_solves"] = faults
    return out


def ours(*args, **kwargs) -> dict:
    """time_our_step, summarised with its count of failed solves."""
    samples = time_our_step(*args, **kwargs)
    return percentiles(samples, time_our_step.last_faults)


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


def bench_pose_vs_pink(n: int, rng) -> dict:
    kin = _kinematics("panda")
    configs = _random_configs(kin, n, rng)
    targets = [_target_near(kin, q, rng) for q in configs]
    program = program_from_data(pose_program())
    out = {}
    pink_s = time_pink(configs, targets)
    out["pink_daqp"] = percentiles(pink_s)
    for solver in SOLVERS:
        out[f"robohow_{solver}"] = ours(kin, program, configs, targets, solver)
        out[f"ratio_{solver}_vs_pink_p50"] = round(out[f"robohow_{solver}"]["p50_us"] / out["pink_daqp"]["p50_us"], 3)
    return out


def bench_drawer_s1(n: int, rng) -> dict:
    """The three-level S.1 step of the shipped drawer program on the simulation's panda
    description (its TCP, finger pads and control defaults), the handle in its reach box."""
    from sim.robots import robot_description

    desc = robot_description("panda")
    kin = RobotKinematics(desc.urdf_path(), controlled_joints=list(desc.controlled_joints), mimic=desc.mimic,
                          aliases={k: FrameAlias(*v) for k, v in desc.frames.items()})
    program = load_program(ROOT / "tests" / "data" / "drawer_program.json")
    handle_R = np.column_stack([[-1, 0, 0], [0, 0, 1], [0, 1, 0]])  # x toward the robot, z along world y
    lo, hi = (np.asarray(v) for v in desc.handle_reach)
    handle = 0.5 * (lo + hi)

    def objects(name):
        return handle, handle_R, np.zeros(3), np.zeros(3)

    home = np.array([desc.home.get(j, 0.0) for j in kin.controlled_joints])
    configs = [home + rng.normal(scale=0.2, size=kin.n) * (np.arange(kin.n) < len(desc.arm_joints))
               for _ in range(n)]
    out = {}
    for solver in SOLVERS:
        out[solver] = ours(kin, program, configs, [(None, None)] * n, solver, task="approach", objects=objects)
    return out


def bench_scaling(n: int, rng) -> dict:
    out = {"constraints": {}, "robots": {}}
    kin = _kinematics("panda")
    configs = _random_configs(kin, n, rng)
    targets = [_target_near(kin, q, rng) for q in configs]
    for rows in (10, 20, 50, 100):
        program = program_from_data(pose_program(extra_rows=rows - 6))
        out["constraints"][str(rows)] = {s: ours(kin, program, configs, targets, s) for s in SOLVERS}
    program = program_from_data(pose_program(extra_rows=4))
    for robot in ("panda", "tiago", "romeo"):
        kin_r = _kinematics(robot, all_joints=True)
        configs_r = _random_configs(kin_r, n, rng)
        targets_r = [_target_near(kin_r, q, rng) for q in configs_r]
        out["robots"][robot] = {"dof": kin_r.n, **{s: ours(kin_r, program, configs_r, targets_r, s)
                                                   for s in SOLVERS}}
    return out


def _targets(report: dict) -> dict:
    """Each target of the issue with the measured figure and whether it is met (default solver)."""
    ratio = report["pose_vs_pink"]["ratio_daqp_vs_pink_p50"]
    s1 = report["drawer_s1"]["daqp"]["p50_us"]
    rows = report["scaling"]["constraints"]
    out = {"pose_ratio_p50": {"target": "<= 0.7", "measured": ratio, "met": ratio <= 0.7},
           "drawer_s1_p50_us": {"target": "<= 150", "measured": s1, "met": s1 <= 150}}
    for solver in SOLVERS:
        # linear or better: 10x the constraints costs at most ~10x the time
        growth = rows["100"][solver]["p50_us"] / rows["10"][solver]["p50_us"]
        out[f"constraint_scaling_{solver}"] = {"target": "10 -> 100 constraints: <= 10x", "measured": round(growth, 2),
                                               "met": growth <= 10.0}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    ap.add_argument("--samples", type=int, default=400, help="configurations per measurement (default 400)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    report = {"benchmark": "controller_step", "samples": args.samples}
    steps = [("pose_vs_pink", bench_pose_vs_pink), ("drawer_s1", bench_drawer_s1), ("scaling", bench_scaling)]
    for name, fn in steps:
        print(f"[bench] {name} ...", file=sys.stderr, flush=True)
        report[name] = fn(args.samples, rng)
    report["targets"] = _targets(report)
    report["wall_s"] = round(time.perf_counter() - t0, 1)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for k, v in report.items():
            print(f"{k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
