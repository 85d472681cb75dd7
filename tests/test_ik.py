"""tdcac_arm.ik and the tool-path references: damped least squares converges; the joint
reference of a path reproduces it by forward kinematics to 1e-6 m at the controller's times,
with velocities consistent with the Jacobian; paths out of reach or through a singularity are
refused naming the sample and its time."""

import numpy as np
import pinocchio as pin
import pytest

from tdcac_arm import ConfigError, Robot, UnknownNameError
from tdcac_arm.ik import frame_id, solve_pose
from tdcac_arm.references.paths import Circle, Line, PoseWaypoints, rest_to_rest
from tdcac_arm.task_space import ToolPathTrajectory, tool_poses
from tdcac_arm.trajectory import trajectory_from_dict


@pytest.fixture(scope="module")
def ur5():
    return Robot.load("ur5")


def _home_pose(robot, frame="tool0"):
    P, R = tool_poses(robot, frame, robot.home[None])
    return P[0], R[0]


def test_dls_reaches_random_reachable_poses(ur5):
    rng = np.random.default_rng(3)
    fid = frame_id(ur5, "tool0")
    for _ in range(10):
        q_goal = ur5.home + rng.uniform(-0.4, 0.4, ur5.n)  # near home: one IK branch
        P, R = tool_poses(ur5, "tool0", q_goal[None])
        q, res, it = solve_pose(ur5, fid, P[0], R[0], ur5.home)
        assert res < 1e-10 and it < 30
        P2, R2 = tool_poses(ur5, "tool0", q[None])
        assert np.linalg.norm(P2[0] - P[0]) < 1e-10
        assert np.linalg.norm(pin.log3(R[0] @ R2[0].T)) < 1e-10


def test_rest_to_rest_profile():
    t = np.linspace(0, 2, 2001)
    s, ds, dds = rest_to_rest(t, 2.0, 0.5)
    assert s[0] == 0 and s[-1] == pytest.approx(1.0, abs=1e-15)
    assert ds[0] == ds[-1] == dds[0] == dds[-1] == 0.0
    np.testing.assert_allclose(ds[750:1250], 1 / 1.5, rtol=1e-12)  # the constant speed
    # central differences, h = 1 ms: truncation h^2 / 6 times s''' (~15) and s'''' (~300)
    np.testing.assert_allclose(np.gradient(s, t)[1:-1], ds[1:-1], atol=1e-5)
    np.testing.assert_allclose(np.gradient(ds, t)[1:-1], dds[1:-1], atol=1e-4)


def test_circle_reference_reproduces_the_path_at_controller_times(ur5):
    traj = trajectory_from_dict({"type": "circle", "frame": "tool0", "radius": 0.1,
                                 "normal": [0.0, 0.3, 1.0], "turns": 2, "duration": 2.0}, ur5.n,
                                robot=ur5)
    assert isinstance(traj, ToolPathTrajectory)
    t = np.arange(0, 2001) * 1e-3  # L = 1 ms
    q, qd, qdd = traj.sample(t[:, None])
    P, R = tool_poses(ur5, "tool0", q)
    p0, R0 = _home_pose(ur5)
    x = traj.path.pose(t, p0, R0)
    assert np.linalg.norm(P - x.p, axis=1).max() < 1e-6
    rot = max(np.linalg.norm(pin.log3(x.R[k] @ R[k].T)) for k in range(0, len(t), 10))
    assert rot < 1e-6
    # the geometry: on a 0.1 m circle about the home position, in the plane normal to n
    n = np.array([0.0, 0.3, 1.0]) / np.linalg.norm([0.0, 0.3, 1.0])
    np.testing.assert_allclose(np.linalg.norm(P - p0, axis=1), 0.1, atol=1e-6)
    assert np.abs((P - p0) @ n).max() < 1e-6
    # joint velocity from the Jacobian: J q' = x' (and q' is q's derivative)
    model, data = ur5.model, ur5.model.createData()
    for k in (250, 900, 1600):
        J = pin.computeFrameJacobian(model, data, q[k], frame_id(ur5, "tool0"),
                                     pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J @ qd[k], np.r_[x.dp[k], x.w[k]], atol=1e-6)
    np.testing.assert_allclose(np.gradient(q, t, axis=0)[1:-1], qd[1:-1], atol=1e-4)
    np.testing.assert_allclose(np.gradient(qd, t, axis=0)[1:-1], qdd[1:-1], atol=2e-2)
    assert qd[0].tolist() == [0.0] * 6 and np.abs(qdd[0]).max() < 1e-9  # starts at rest
    d = traj.to_dict()
    assert d["type"] == "circle" and d["ik"]["max_position_residual_m"] < 1e-9
    assert d["ik"]["max_interpolation_error_m"] < 1e-8


def test_line_and_pose_waypoints_by_slerp(ur5):
    p0, R0 = _home_pose(ur5)
    line = ToolPathTrajectory.solve(ur5, Line.create("tool0", p0 + [-0.1, 0.1, 0.05], 1.0))
    P, _ = tool_poses(ur5, "tool0", line.sample(np.array([[0.0], [0.5], [1.0], [2.0]]))[0])
    np.testing.assert_allclose(P[2], p0 + [-0.1, 0.1, 0.05], atol=1e-9)
    np.testing.assert_allclose(P[1], p0 + [-0.05, 0.05, 0.025], atol=1e-9)  # symmetric timing
    np.testing.assert_allclose(P[3], P[2], atol=1e-12)  # holds after the end
    rpy0 = pin.rpy.matrixToRpy(R0)
    path = PoseWaypoints.create("tool0", [0.0, 1.0], [p0, p0 + [0.0, 0.05, 0.0]],
                                [rpy0, rpy0 + [0.0, 0.3, 0.0]])
    traj = ToolPathTrajectory.solve(ur5, path)
    t = np.linspace(0, 1, 11)
    _, R = tool_poses(ur5, "tool0", traj.sample(t[:, None])[0])
    Rb = pin.rpy.rpyToMatrix(*(rpy0 + [0.0, 0.3, 0.0]))
    axis = pin.log3(R0.T @ Rb)
    for k, s in enumerate((10 * t**3 - 15 * t**4 + 6 * t**5)):  # SLERP timed by the step
        np.testing.assert_allclose(R[k], R0 @ pin.exp3(s * axis), atol=1e-8)


def test_out_of_reach_and_singular_paths_are_refused(ur5):
    with pytest.raises(ConfigError, match=r"path sample \d+ \(t = [0-9.]+ s\).*leaves the workspace"):
        ToolPathTrajectory.solve(ur5, Circle.create("tool0", 1.5, [0, 0, 1], 1, 2.0))
    # the tool onto the base axis: the shoulder singularity
    with pytest.raises(ConfigError, match=r"path sample \d+ \(t = [0-9.]+ s\).*singular"):
        ToolPathTrajectory.solve(ur5, Line.create("tool0", [0.0, 0.0, 0.36], 1.0))
    with pytest.raises(UnknownNameError, match="frame"):
        ToolPathTrajectory.solve(ur5, Line.create("tool9", [0.0, 0.0, 0.36], 1.0))
    with pytest.raises(ConfigError, match="needs the robot"):
        trajectory_from_dict({"type": "line", "frame": "tool0", "end": [0, 0, 0.5],
                              "duration": 1.0}, 6)
