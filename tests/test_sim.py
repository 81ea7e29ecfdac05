"""Fast tests of the PyBullet simulation layer (sim/)."""
from __future__ import annotations

import os

import numpy as np
import pytest

from sim.articulated import ArticulatedModel, JointModel, LinkModel, ShapeModel, load_articulated
from sim.bullet_robot import BulletRobot
from sim.platform import PlatformModel, PlatformModelError, simulated_platforms
from sim.scene import PlacementError, build_scene, object_model
from sim.world import World, quiet_stdout

import pybullet as p

ROBOT_NAMES = ["panda", "pr2", "tiago", "talos"]
pytestmark = pytest.mark.java  # the platform and object models come from the reasoned knowledge base


@pytest.fixture(scope="module")
def kb():
    from ontology.kb import KnowledgeBase

    return KnowledgeBase.load()


@pytest.fixture(scope="module")
def models(kb):
    return {name: PlatformModel.from_kb(kb, name) for name in ROBOT_NAMES}


@pytest.fixture
def world():
    w = World()
    yield w
    w.close()


# ----------------------------------------------------------------------- world
def test_world_basics(world):
    params = p.getPhysicsEngineParameters(physicsClientId=world.client)
    assert params["gravityAccelerationZ"] == pytest.approx(-9.81)
    assert params["fixedTimeStep"] == pytest.approx(1.0 / 240.0)
    assert world.plane_id is not None
    world.step(24)
    assert world.time == pytest.approx(24 * world.time_step)
    img = world.render_rgb(64, 48, target=(0, 0, 0), distance=2.0, yaw=30, pitch=-30)
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8


def test_world_context_manager_closes():
    with World() as w:
        cid = w.client
        assert p.isConnected(physicsClientId=cid)
    assert w.closed and not p.isConnected(physicsClientId=cid)


def test_quiet_stdout_silences_fd1(capfd):
    with quiet_stdout():
        os.write(1, b"hidden-text\n")
    os.write(1, b"visible-text\n")
    out = capfd.readouterr().out
    assert "hidden-text" not in out and "visible-text" in out


# ----------------------------------------------------------------------- platform models
def test_platform_models_come_from_the_knowledge_base(kb, models):
    assert set(ROBOT_NAMES) <= set(simulated_platforms(kb))
    assert "boxy" not in simulated_platforms(kb)  # described for reasoning only
    for name, d in models.items():
        assert set(d.gripper.joints) <= set(d.controlled_joints)
        assert not set(d.mimic) & set(d.controlled_joints)
        assert all(m in d.controlled_joints for m, _, _ in d.mimic.values())
        assert {"tool", "hand", "finger_left", "finger_right", "base", "reach"} <= set(d.frames)
        assert np.all(np.array(d.reach.upper) > np.array(d.reach.lower))
        assert os.path.isfile(d.urdf)
        assert all(d.velocity_limit(j) > 0 for j in d.controlled_joints)
    assert models["panda"].base_kind == "fixed" and models["panda"].controlled_joints[:2] == ("panda_joint1", "panda_joint2")
    # the pr2's omnidirectional base component makes a planar base; its torso lift is driven
    assert models["pr2"].base_kind == "planar" and "torso_lift_joint" in models["pr2"].controlled_joints
    assert models["pr2"].base_dofs == ("base_x", "base_y", "base_yaw")


def test_unknown_or_unsimulated_robot_is_explained(kb):
    with pytest.raises(PlatformModelError, match="unknown robot 'r2d2'.*panda"):
        PlatformModel.from_kb(kb, "r2d2")
    with pytest.raises(PlatformModelError, match="boxy: is described for reasoning only"):
        PlatformModel.from_kb(kb, "boxy")


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_urdf_is_example_robot_datas(models, name):
    """The platform's URDF is one of example-robot-data's models (TALOS: talos_full_v2, whose
    gripper fingers are joints), with every driven joint in it."""
    from sim.platform import erd_robots_dir
    from sim.urdf import Urdf

    d = models[name]
    assert os.path.commonpath([d.urdf, os.path.realpath(erd_robots_dir())]) == os.path.realpath(erd_robots_dir())
    urdf = Urdf.read(d.urdf)
    assert all(urdf.joint(j).movable for j in d.controlled_joints)


# ----------------------------------------------------------------------- robot
@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_joint_name_round_trip(world, models, name):
    d = models[name]
    r = BulletRobot(world, d)
    rng = np.random.default_rng(0)
    values = {}
    for j in r.movable_joints:
        if j in d.mimic:
            continue
        lo, hi = r.joint_limits[j]
        values[j] = float(rng.uniform(-3.0, 3.0)) if hi < lo else float(rng.uniform(lo, hi))
    r.reset_joints(values)
    names = list(values)
    np.testing.assert_allclose(r.joint_positions(names), [values[n] for n in names], atol=1e-9)
    np.testing.assert_allclose(r.joint_velocities(names), 0.0, atol=1e-12)
    # mimic followers were set from their master
    for j, (m, mult, off) in d.mimic.items():
        assert r.joint_positions([j])[0] == pytest.approx(mult * values[m] + off, abs=1e-9)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_home_posture_is_held(world, models, name):
    d = models[name]
    r = BulletRobot(world, d)
    world.step(120)
    q = r.joint_values()
    for j, v in d.home.items():  # TALOS stands free: its joints settle under load by < 0.6°
        assert q[j] == pytest.approx(v, abs=1e-2 if d.base_kind == "floating" else 5e-3), j


@pytest.mark.parametrize("name", [n for n in ROBOT_NAMES if n != "tiago"])  # tiago's Hey5 curls its fingers
def test_tool_frame_convention(world, models, name):
    """The generic frames of a parallel gripper (tiago's power grasp closes three fingers
    around the bar against the palm: no pads on the tool's y axis)."""
    d = models[name]
    r = BulletRobot(world, d)
    g = d.gripper
    master = g.joints[0]
    r.reset_joints({master: g.open_position})
    P, R = r.frame_pose("tool")
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-9)
    fl0, fr0 = r.frame_pose("finger_left")[0], r.frame_pose("finger_right")[0]
    assert np.linalg.norm(fl0 - fr0) == pytest.approx(g.open_width, abs=3e-3)
    # pads lie on the tool y axis: left at +y, right at -y, midpoint on the tool z axis
    yl = R.T @ (fl0 - P)
    yr = R.T @ (fr0 - P)
    assert yl[1] > 0.03 and yr[1] < -0.03
    mid = R.T @ ((fl0 + fr0) / 2 - P)
    assert abs(mid[0]) < 2e-3 and abs(mid[1]) < 2e-3 and abs(mid[2]) < 0.02
    # closing the master moves the pads toward each other along tool y
    mid_q = 0.5 * (g.open_position + g.closed_position)
    r.reset_joints({master: mid_q})
    P2, R2 = r.frame_pose("tool")
    np.testing.assert_allclose(P2, P, atol=1e-9)  # tool frame does not move with the fingers
    dl = R.T @ (r.frame_pose("finger_left")[0] - fl0)
    dr = R.T @ (r.frame_pose("finger_right")[0] - fr0)
    assert dl[1] < -0.01 and dr[1] > 0.01
    assert abs(dl[0]) < 1e-3 and abs(dr[0]) < 1e-3          # no motion along tool x
    assert abs(dl[1] + dr[1]) < 2e-3                           # symmetric
    assert r.gripper_width() < g.open_width - 0.02
    assert r.gripper_width() == pytest.approx(g.width_for_position(mid_q), abs=2e-3)
    assert g.position_for_width(g.width_for_position(mid_q)) == pytest.approx(mid_q, abs=1e-9)
    # hand (palm) is behind the tool along the approach axis
    Ph, _ = r.frame_pose("hand")
    assert (R.T @ (Ph - P))[2] < -0.09


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_mimic_followers_track_master(world, models, name):
    d = models[name]
    r = BulletRobot(world, d)
    masters = [g.joints[0] for g in d.grippers]  # every hand's gripper (TALOS' two)
    closing = {g.joints[0]: float(np.sign(g.closed_position - g.open_position)) for g in d.grippers}
    for _ in range(60):
        r.command_velocities(masters, [closing[m] * g.close_speed for m, g in zip(masters, d.grippers)])
        world.step(2)
    for m, g in zip(masters, d.grippers):
        qm = r.joint_positions([m])[0]
        assert closing[m] * (qm - g.open_position) > 0.2 * abs(g.open_position - g.closed_position), m
        assert r.gripper_width(g.hand) == pytest.approx(g.width_for_position(qm), abs=3e-3), m
    for j, (master, mult, off) in d.mimic.items():
        qm = r.joint_positions([master])[0]
        assert r.joint_positions([j])[0] == pytest.approx(mult * qm + off, abs=0.01), j


def test_base_link_pose_corrects_inertial_offset(world, models):
    r = BulletRobot(world, models["panda"], base_position=(0.3, -0.2, 0.0), base_yaw=0.5)
    P, R = r.link_pose("panda_link0")
    np.testing.assert_allclose(P, [0.3, -0.2, 0.0], atol=1e-9)
    c, s = np.cos(0.5), np.sin(0.5)
    np.testing.assert_allclose(R, [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-9)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_wrench_is_zero_after_tare_at_rest(world, models, name):
    r = BulletRobot(world, models[name])
    world.step(120)
    raw = r.raw_wrench_world()
    assert raw[2] < -5.0  # the hand's weight, pointing down (environment on the hand)
    r.tare()
    world.step(120)
    wr = r.wrench_world()
    assert np.linalg.norm(wr[:3]) < 0.5
    assert np.linalg.norm(wr[3:]) < 0.05


def test_wrench_sign_with_external_force(world, models):
    r = BulletRobot(world, models["panda"])
    world.step(60)
    r.tare()
    hand = r.link_index["panda_hand"]
    P, _ = r.link_pose("panda_hand")
    f = np.array([0.0, 5.0, 0.0])
    for _ in range(60):
        p.applyExternalForce(r.id, hand, f.tolist(), P.tolist(), p.WORLD_FRAME,
                             physicsClientId=world.client)
        world.step(1)
    wr = r.wrench_world()
    np.testing.assert_allclose(wr[:3], f, atol=0.5)


def _drive(world, robot, twist, seconds):
    n = len(robot.description.base_dofs) + len(robot.description.controlled_joints)
    for _ in range(int(seconds * 120)):
        qdot = np.zeros(n)
        qdot[:3] = twist
        robot.command(qdot, 1 / 120)
        world.step(2)


def test_wheeled_base_follows_its_twist_in_the_base_frame(world, models):
    r = BulletRobot(world, models["pr2"], base_position=(0.0, 0.0, 0.0), base_yaw=np.pi / 2)
    _drive(world, r, (0.2, 0.0, 0.0), 2.0)  # forward, which is world +y at yaw pi/2
    P, R, twist = r.base_state()
    assert P[1] == pytest.approx(0.4, abs=0.03) and abs(P[0]) < 0.01
    assert twist[0] == pytest.approx(0.2, abs=0.01) and abs(twist[1]) < 0.01
    _drive(world, r, (0.0, 0.0, 0.5), 1.0)
    assert r.base_yaw() == pytest.approx(np.pi / 2 + 0.5, abs=0.03)


def test_wheeled_base_stops_at_a_wall(world, models):
    cid = world.client
    wall = p.createMultiBody(0, p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.05, 2.0, 1.0], physicsClientId=cid),
                             basePosition=[1.2, 0.0, 1.0], physicsClientId=cid)
    r = BulletRobot(world, models["pr2"])
    _drive(world, r, (0.3, 0.0, 0.0), 5.0)  # 1.5 m of commands toward a wall 1.15 m away
    x5 = r.base_state()[0][0]
    _drive(world, r, (0.3, 0.0, 0.0), 1.0)
    assert r.base_state()[0][0] == pytest.approx(x5, abs=1e-3) and x5 < 1.0  # stopped
    contacts = [c for c in p.getContactPoints(bodyA=r.id, bodyB=wall, physicsClientId=cid)
                if c[3] == r.link_index["base_link"]]
    assert contacts, "the base should touch the wall"
    assert min(c[8] for c in contacts) > -0.01  # at the wall's face, not through it (penetration < 1 cm)
    assert all(c[5][0] < 1.15 + 0.01 for c in contacts)
    assert r.contact_force(wall) > 100.0


# ----------------------------------------------------------------------- objects
def test_the_chest_is_built_from_its_model(world, kb):
    model = object_model(kb, "chest_of_drawers")
    assert "<robot" in model.to_urdf()
    assert model.support_height == pytest.approx(0.55)
    chest = load_articulated(world, model, position=(1.0, 0.0, 0.3), yaw=np.pi)
    assert set(chest.links) >= {"body", "drawer", "handle", "handle_rest"}
    assert chest.published_values() == {"chest/drawer_joint": pytest.approx(0.0, abs=1e-9)}
    # resistance (8 N) holds the drawer against a smaller force
    world.step(120)
    assert chest.joint_value("drawer_joint") == pytest.approx(0.0, abs=1e-4)
    hi = chest.link_index("handle")
    _, R, _, _ = chest.link_state("handle_rest")
    out = R[:, 0]  # opening direction

    def pull(force, steps):
        for _ in range(steps):
            P = chest.link_state("handle")[0]
            p.applyExternalForce(chest.id, hi, (force * out).tolist(), P.tolist(), p.WORLD_FRAME,
                                 physicsClientId=world.client)
            world.step(1)
    pull(5.0, 120)
    assert chest.joint_value("drawer_joint") < 1e-3
    pull(30.0, 240)
    assert 0.05 < chest.joint_value("drawer_joint") <= 0.30 + 1e-3
    pull(80.0, 480)
    assert chest.joint_value("drawer_joint") <= 0.30 + 2e-3
    pull(-80.0, 720)
    assert chest.joint_value("drawer_joint") >= -2e-3


def test_handle_frames(world, kb):
    model = object_model(kb, "chest_of_drawers")
    chest = load_articulated(world, model, position=(1.0, 0.2, 0.4), yaw=np.pi + 0.1)
    Ph, Rh, _, _ = chest.link_state("handle")
    Pr, Rr, _, _ = chest.link_state("handle_rest")
    np.testing.assert_allclose(Ph, Pr, atol=1e-6)
    np.testing.assert_allclose(Rh, Rr, atol=1e-6)
    # handle axes: z along the bar (horizontal), x out of the front (toward -x world for a
    # chest facing -x), y down
    assert abs(Rh[2, 2]) < 1e-6 and abs(Rh[2, 0]) < 1e-6
    assert Rh[0, 0] < -0.9
    assert Rh[2, 1] == pytest.approx(-1.0, abs=1e-6)
    c, s = np.cos(chest.yaw), np.sin(chest.yaw)
    np.testing.assert_allclose(Pr, chest.position + np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
                               @ model.feature_position("HandleRestPoint"), atol=1e-6)
    chest.set_joint_value("drawer_joint", 0.12)
    Ph2, Rh2, _, _ = chest.link_state("handle")
    np.testing.assert_allclose(Ph2 - Pr, 0.12 * Rr[:, 0], atol=1e-6)
    np.testing.assert_allclose(Rh2, Rr, atol=1e-6)
    # link velocity of the sliding drawer is along the opening direction
    chest.set_resistance("drawer_joint", 0.0)
    p.resetJointState(chest.id, chest.joints["drawer_joint"], 0.12, 0.1, physicsClientId=world.client)
    _, _, v, w = chest.link_state("handle")
    np.testing.assert_allclose(v, 0.1 * Rr[:, 0], atol=1e-6)
    np.testing.assert_allclose(w, 0.0, atol=1e-9)


def _button_model(**joint) -> ArticulatedModel:
    box = ShapeModel("box", (0.0, 0.0, 0.05), (0.0, 0.0, 0.0), (0.1, 0.1, 0.1))
    knob = ShapeModel("cylinder", (0.0, 0.0, 0.0), (0.0, 1.5708, 0.0), (0.01, 0.01, 0.01))
    return ArticulatedModel("test_button", "device", "body",
                            (LinkModel("body", (box,)), LinkModel("button", (knob,), mass=0.02)),
                            (JointModel("button_joint", "prismatic", "body", "button", (0.05, 0.0, 0.05), (0, 0, 0),
                                        (-1.0, 0.0, 0.0), 0.0, 0.004, **joint),))


def test_a_spring_returns_a_pressed_button_and_a_latch_toggles(world):
    device = load_articulated(world, _button_model(resistance=0.05, damping=5.0, spring=(500.0, 0.0),
                                                   latch=(0.0035, "power_on")), position=(0, 0, 0), yaw=0.0)
    li = device.link_index("button")
    assert device.published_values() == {"device/button_joint": 0.0, "device/power_on": 0.0}

    def press(force, steps):
        for _ in range(steps):
            P = device.link_state("button")[0]
            p.applyExternalForce(device.id, li, [-force, 0, 0], P.tolist(), p.WORLD_FRAME, physicsClientId=world.client)
            world.step(1)
    press(1.0, 60)  # 1 N against 500 N/m: 2 mm in, short of the latch
    assert device.joint_value("button_joint") == pytest.approx(0.002, abs=5e-4)
    assert device.latch_state["power_on"] == 0.0
    press(5.0, 60)  # bottoms out past the latch
    assert device.latch_state["power_on"] == 1.0
    world.step(240)  # released: the spring pushes it back out
    assert device.joint_value("button_joint") < 5e-4
    press(5.0, 60)
    world.step(240)
    assert device.published_values()["device/power_on"] == 0.0  # toggled off again


# ----------------------------------------------------------------------- scene
@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_scene_deterministic_in_reach_and_on_its_support(kb, models, name):
    d = models[name]
    chest = object_model(kb, "chest_of_drawers")
    anchors = []
    for seed in (3, 3, 4):
        with World() as w:
            sc = build_scene(w, d, [chest], seed=seed)
            P, R, _, _ = sc.link_state("chest/handle_rest")
            anchors.append(P)
            P0, R0, _ = sc.robot.base_state()  # the reach region is in the base frame
            lo, hi = np.array(d.reach.lower), np.array(d.reach.upper)
            local = R0.T @ (P - P0)
            assert np.all(local >= lo - 1e-6) and np.all(local <= hi + 1e-6)
            np.testing.assert_allclose(P, sc.anchor, atol=1e-6)
            assert abs(sc.object_yaw - np.pi) <= np.deg2rad(10.0) + 1e-12
            assert R[0, 0] < -np.cos(np.deg2rad(10.0)) + 1e-9  # the handle faces the robot
            body = sc.objects["chest"]
            assert body.link_pose("body")[0][2] == pytest.approx(0.55)  # on its 0.55 m support
            assert len(sc.supports) == 1
            assert sc.object_values() == {"chest/drawer_joint": pytest.approx(0.0, abs=1e-9)}
            w.step(10)
            assert sc.robot.contact_force(body.id) == 0.0  # at home, not touching the chest
    np.testing.assert_allclose(anchors[0], anchors[1], atol=0)
    assert np.linalg.norm(anchors[0] - anchors[2]) > 1e-4


def test_far_placement_and_an_unreachable_height(kb, models):
    chest = object_model(kb, "chest_of_drawers")
    with World() as w:
        sc = build_scene(w, models["pr2"], [chest], seed=5, placement="far")
        assert 1.5 - 1e-9 <= np.linalg.norm(sc.anchor[:2]) <= 3.0 + 1e-9
        facing = sc.link_state("chest/handle")[1][:, 0]  # the handle's outward axis
        assert facing[:2] @ (-sc.anchor[:2] / np.linalg.norm(sc.anchor[:2])) > np.cos(np.deg2rad(10.5))
    low = ArticulatedModel(chest.name, chest.scene_name, chest.root, chest.links, chest.joints, chest.features, 0.0)
    with World() as w, pytest.raises(PlacementError, match="0.27 m high .* outside panda's reach of 0.78-0.90 m"):
        build_scene(w, models["panda"], [low], seed=0)


def test_scene_unknown_object(world, kb, models):
    sc = build_scene(world, models["panda"], [object_model(kb, "chest_of_drawers")], seed=0)
    with pytest.raises(KeyError):
        sc.link_state("fridge/door")


# ----------------------------------------------------------------------- grasp
def test_gripper_closes_on_a_box_with_both_fingers(world, models):
    from scipy.spatial.transform import Rotation

    d = models["panda"]
    r = BulletRobot(world, d)
    P, R = r.frame_pose("tool")
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.02, 0.01, 0.02],
                                 physicsClientId=world.client)
    box = p.createMultiBody(0, col, basePosition=P.tolist(),
                            baseOrientation=Rotation.from_matrix(R).as_quat().tolist(),
                            physicsClientId=world.client)
    world.step(1)
    assert r.finger_contacts(box) == {"finger_left": 0.0, "finger_right": 0.0}
    m = d.gripper.joints[0]
    for _ in range(80):
        r.command_velocities([m], [-d.gripper.close_speed])
        world.step(2)
    f = r.finger_contacts(box)
    assert f["finger_left"] > 5.0 and f["finger_right"] > 5.0  # both fingers squeeze
    assert r.finger_contacts() == f  # on anything but the robot: the box only
    assert r.gripper_width() == pytest.approx(0.02, abs=2e-3)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_frames_agree_with_the_controller_kinematics(world, models, name):
    """The generic frames of the simulated robot match the controller's kinematic model
    (pinocchio, with the platform's base kind) for the same joints and base pose."""
    from planner.runner import make_kinematics

    d = models[name]
    r = BulletRobot(world, d, base_position=(0.2, -0.1, 0.0), base_yaw=0.4)
    P0, R0, _ = r.base_state()
    kin = make_kinematics(d, P0, np.arctan2(R0[1, 0], R0[0, 0]))
    rng = np.random.default_rng(1)
    for _ in range(3):
        values = dict(d.home)
        for j in d.controlled_joints:
            lo, hi = r.joint_limits[j]
            values[j] = float(rng.uniform(-2.5, 2.5)) if hi < lo else float(rng.uniform(lo, hi))
        r.reset_joints(d.with_mimic(values))
        if d.base_kind != "fixed":
            P, R, _ = r.base_state()
            kin.set_base_pose(P, R, refresh=False)
        kin.set_ordered_positions(kin.joint_names, r.joint_positions(kin.joint_names))
        for alias in d.frames:
            P, R = r.frame_pose(alias)
            fs = kin.frame_state(f"robot/{alias}")
            np.testing.assert_allclose(fs.position, P, atol=1e-5, err_msg=alias)
            np.testing.assert_allclose(fs.rotation, R, atol=1e-5, err_msg=alias)


def test_a_head_camera_leaves_out_its_own_mount_and_restores_it(world, models):
    """pr2's high_def_frame box has its front face on the wide-stereo camera's eye plane
    (TinyRenderer hung on it): it is part of the housing, the head itself is not, and the
    mount's colours come back after the image."""
    import pybullet as p

    from perception.camera import CameraIntrinsics, Pose
    from sim.camera import housing_links, render

    r = BulletRobot(world, models["pr2"])
    frame = models["pr2"].camera.frame
    camera_link = r.link_index[r.description.frames[frame].parent_link]
    housing = housing_links(world.client, r.id, camera_link)
    names = {p.getJointInfo(r.id, li, physicsClientId=world.client)[12].decode() for _, li in housing}
    assert {"high_def_frame", "double_stereo_link", "wide_stereo_optical_frame"} <= names
    assert not names & {"head_tilt_link", "head_pan_link", "base_link"}
    before = p.getVisualShapeData(r.id, physicsClientId=world.client)
    cam = Pose.of(*r.frame_pose(frame))
    image = render(world.client, cam.position, cam.rotation, CameraIntrinsics.from_vertical_fov(160, 120, 1.0),
                   shadow=False, hidden=housing)
    assert image.shape == (120, 160, 3)
    assert p.getVisualShapeData(r.id, physicsClientId=world.client) == before
