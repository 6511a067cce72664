"""The RACER-7-1.4-like arm: URDF, kinematics, IK, the six poses (robot_emulator.arm_model)."""
import numpy as np
import pytest

from dob_control.common.poses import default_poses_file, load_poses
from robot_emulator.arm_model import JOINT_NAMES, ArmModel


@pytest.fixture(scope='module')
def arm():
    return ArmModel()


def test_urdf_joints_and_limits_follow_spec(arm):
    assert arm.model.nq == 6
    assert [arm.model.names[i] for i in range(1, 7)] == list(JOINT_NAMES)
    np.testing.assert_allclose(arm.lower, [-2.88, -1.48, -2.93, -3.67, -2.36, -47.1])
    np.testing.assert_allclose(arm.upper, [2.88, 2.71, 0.0, 3.67, 2.36, 47.1])


def test_reach_about_1_4_m(arm):
    p, _ = arm.fk(np.zeros(6))  # upper arm vertical, forearm horizontal
    assert p[2] == pytest.approx(0.1766 + 0.25344 + 0.58996 + 0.08925)
    assert p[0] == pytest.approx(0.15 + 0.593 + 0.086)
    reach = 0.15 + 0.58996 + np.hypot(0.593, 0.08925) + 0.086
    assert 1.35 < reach < 1.45


def test_poses_file_six_named_poses(arm):
    poses = load_poses()
    assert default_poses_file().exists()
    assert [p.number for p in poses] == [1, 2, 3, 4, 5, 6]
    assert poses[0].name == 'nominal'
    elbows = [np.array(p.joints)[2] for p in poses]
    assert max(elbows) - min(elbows) > 0.3  # elbow variation
    pos = np.array([p.position for p in poses])
    assert np.ptp(pos, axis=0).min() > 0.3  # spread over the workspace on every axis
    for p in poses:
        tcp, R = arm.fk(np.array(p.joints))
        np.testing.assert_allclose(tcp, p.position, atol=2e-6)
        assert arm.limit_violation(np.array(p.joints), margin=0.2) is None
        assert arm.task_figures(np.array(p.joints)).sigma_min > 0.15
        q = p.orientation
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-8)


def test_ik_round_trip_from_a_nearby_configuration(arm):
    q0 = np.array(load_poses()[0].joints)
    p, R = arm.fk(q0)
    q, ok, err = arm.ik(p + [0.01, -0.02, 0.015], R, q0)
    assert ok and err < 1e-9
    p2, R2 = arm.fk(q)
    np.testing.assert_allclose(p2, p + [0.01, -0.02, 0.015], atol=1e-9)
    np.testing.assert_allclose(R2, R, atol=1e-9)


def test_task_figures_symmetric_positive_definite(arm):
    for p in load_poses():
        tf = arm.task_figures(np.array(p.joints))
        for A in (tf.link_inertia, tf.motor_inertia, tf.stiffness):
            np.testing.assert_allclose(A, A.T, rtol=1e-12, atol=1e-9)
            assert np.all(np.linalg.eigvalsh(A) > 0)


def test_ik_keeps_its_branch_through_the_elbow_singularity(arm):
    """
    Walk the target along +x from pose 1 past full stretch and back, 1 mm at a time.

    The walk goes beyond reach; each IK starts from the previous solution: the joints move
    continuously, the elbow never folds the other way, and the walk back ends where it started.
    """
    q0 = np.array(load_poses()[0].joints)
    p0, R = arm.fk(q0)
    stretch_q3 = -np.pi / 2 + np.arctan2(0.08925, 0.593)
    path = np.r_[np.arange(0, 0.40, 1e-3), np.arange(0.40, -1e-9, -1e-3)]
    q, qs = q0.copy(), []
    for s in path:
        q, _, _ = arm.ik(p0 + [s, 0, 0], R, q)
        qs.append(q.copy())
    qs = np.array(qs)
    assert np.abs(np.diff(qs, axis=0)).max() < 0.2      # IK_MAX_STEP_RAD bounds any jump
    assert np.all(qs[:, 2] >= stretch_q3 - 0.05)         # never past straight
    np.testing.assert_allclose(qs[-1], q0, atol=1e-8)
