"""The Thymio II asset: URDF and meshes load headless in PyBullet, step, and roll as the README says."""

import math

import numpy as np
import pytest

pybullet = pytest.importorskip("pybullet")

from opencsi.core.paths import asset  # noqa: E402

URDF = asset("thymio/thymio.urdf")


@pytest.fixture
def sim():
    from pybullet_utils.bullet_client import BulletClient

    from opencsi.twin.world import load_twin_params

    p = BulletClient(connection_mode=pybullet.DIRECT)
    p.setGravity(0, 0, -9.81)
    p.setTimeStep(0.01)
    p.setPhysicsEngineParameter(numSolverIterations=int(load_twin_params()["physics"]["solver_iterations"]))
    p.createMultiBody(0, p.createCollisionShape(pybullet.GEOM_PLANE))
    body = p.loadURDF(str(URDF), [0, 0, 0.022])
    yield p, body
    p.disconnect()


def _link_pose(p, body):
    com, orn = p.getBasePositionAndOrientation(body)
    info = p.getDynamicsInfo(body, -1)
    inv = p.invertTransform(info[3], info[4])
    pos, o = p.multiplyTransforms(com, orn, *inv)
    return np.array(pos), p.getEulerFromQuaternion(o)[2]


def test_the_urdf_loads_headless_with_two_wheel_joints_a_caster_and_the_readme_masses(sim):
    p, body = sim
    joints = {
        p.getJointInfo(body, j)[1].decode(): p.getJointInfo(body, j) for j in range(p.getNumJoints(body))
    }
    assert set(joints) == {"left_wheel_joint", "right_wheel_joint", "caster_joint"}
    assert joints["left_wheel_joint"][2] == pybullet.JOINT_REVOLUTE
    assert joints["caster_joint"][2] == pybullet.JOINT_FIXED
    masses = [p.getDynamicsInfo(body, link)[0] for link in range(-1, p.getNumJoints(body))]
    assert sum(masses) == pytest.approx(0.2 + 2 * 0.024, abs=1e-9)  # docs/reference.md, "Thymio II"


def test_standing_still_it_rests_on_its_wheels_and_caster_with_the_axle_22_mm_up(sim):
    p, body = sim
    for _ in range(200):
        p.stepSimulation()
    pos, _ = _link_pose(p, body)
    assert pos[2] == pytest.approx(0.022, abs=5e-4)
    _, orn = p.getBasePositionAndOrientation(body)
    roll, pitch, _ = p.getEulerFromQuaternion(orn)
    assert abs(roll) < 0.01 and abs(pitch) < 0.02


def test_driven_wheels_roll_with_a_22_mm_radius_and_turn_about_a_94_mm_track(sim):
    p, body = sim
    for j in (0, 1):
        p.setJointMotorControl2(body, j, pybullet.VELOCITY_CONTROL, targetVelocity=3.0, force=0.05)
    for _ in range(50):
        p.stepSimulation()
    (x0, y0, _), _ = _link_pose(p, body)
    a0 = p.getJointState(body, 0)[0]
    for _ in range(300):
        p.stepSimulation()
    (x1, y1, _), _ = _link_pose(p, body)
    a1 = p.getJointState(body, 0)[0]
    assert math.hypot(x1 - x0, y1 - y0) / (a1 - a0) == pytest.approx(0.022, rel=0.005)
    # spin on the spot: heading change x track / 2 = wheel travel
    p.setJointMotorControl2(body, 0, pybullet.VELOCITY_CONTROL, targetVelocity=-3.0, force=0.05)
    for _ in range(50):
        p.stepSimulation()
    _, yaw0 = _link_pose(p, body)
    b0 = np.array([p.getJointState(body, j)[0] for j in (0, 1)])
    yaws = [yaw0]
    for _ in range(60):
        p.stepSimulation()
        yaws.append(_link_pose(p, body)[1])
    b1 = np.array([p.getJointState(body, j)[0] for j in (0, 1)])
    dyaw = np.unwrap(yaws)[-1] - yaw0
    travel = (b1 - b0) * 0.022
    assert (travel[1] - travel[0]) / dyaw == pytest.approx(0.094, rel=0.02)


def test_the_committed_meshes_are_what_make_meshes_builds():
    import importlib.util

    import trimesh

    spec = importlib.util.spec_from_file_location("make_meshes", asset("thymio/make_meshes.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for name, mesh in mod.make_meshes().items():
        committed = trimesh.load(asset("thymio/meshes") / f"{name}.obj", force="mesh")
        assert np.allclose(committed.bounds, mesh.bounds, atol=1e-6), name
        assert committed.volume == pytest.approx(mesh.volume, rel=1e-4), name
        assert committed.is_watertight, name


def test_the_body_mesh_spans_the_readme_dimensions():
    import trimesh

    body = trimesh.load(asset("thymio/meshes/body.obj"), force="mesh")
    size = body.bounds[1] - body.bounds[0]
    assert size[0] == pytest.approx(0.112, abs=1e-3)  # length
    assert size[1] == pytest.approx(0.117, abs=1e-3)  # width
    assert body.bounds[1][2] + 0.022 == pytest.approx(0.053, abs=1e-3)  # top, above the floor


def test_the_urdf_and_the_meshes_script_take_the_dimensions_of_the_one_geometry_table():
    import xml.etree.ElementTree as ET

    from opencsi.config import RobotConfig
    from opencsi.core.thymio import GEOMETRY
    from opencsi.twin import ideal, robot, sensors

    root = ET.parse(URDF).getroot()
    spheres = {
        link.get("name"): float(link.find("collision/geometry/sphere").get("radius"))
        for link in root.iter("link")
        if link.find("collision/geometry/sphere") is not None
    }
    wheels = [r for name, r in spheres.items() if "wheel" in name]
    assert len(wheels) == 2 and all(r == pytest.approx(GEOMETRY.wheel_radius_m) for r in wheels)
    assert any(
        r == pytest.approx(GEOMETRY.caster_radius_m) for name, r in spheres.items() if "wheel" not in name
    )
    wheel_y = sorted(
        float(j.find("origin").get("xyz").split()[1]) for j in root.iter("joint") if "wheel" in j.get("name")
    )
    assert wheel_y[1] - wheel_y[0] == pytest.approx(GEOMETRY.axle_track_m)
    assert RobotConfig().wheel_base_m == GEOMETRY.axle_track_m
    assert RobotConfig().ground_sensor_x_m == sensors.SENSOR_X_M == ideal.GROUND_SENSOR_X_M
    assert sensors.SENSOR_Y_M == ideal.GROUND_SENSOR_Y_M == GEOMETRY.ground_sensor_y_m
    assert robot.WHEEL_RADIUS_M == robot.AXLE_HEIGHT_M == GEOMETRY.wheel_radius_m
