"""UR16e kinematics: the MJCF chain equals the DH product; the IK Jacobian matches finite differences."""

import mujoco
import numpy as np

from buds.sim import ur16e
from buds.sim.ik import ArmKinematics
from buds.sim.workcell import ARMS, R_DOWN, base_pose, build_xml


def test_mjcf_chain_matches_dh_forward_kinematics():
    model = mujoco.MjModel.from_xml_string(build_xml())
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for arm in ARMS:
        adr = [model.joint(f"{arm}/{n}").qposadr[0] for n in ur16e.JOINT_NAMES]
        pos, rot = base_pose(arm)
        for _ in range(20):
            q = rng.uniform(-np.pi, np.pi, 6)
            data.qpos[adr] = q
            mujoco.mj_kinematics(model, data)
            T = ur16e.dh_forward(q)
            flange = model.body(f"{arm}/flange").id
            np.testing.assert_allclose(data.xpos[flange], pos + rot @ T[:3, 3], atol=1e-5)
            np.testing.assert_allclose(data.xmat[flange].reshape(3, 3), rot @ T[:3, :3], atol=1e-5)
            tcp = model.site(f"{arm}/tcp").id
            kin = ArmKinematics(pos, rot)
            np.testing.assert_allclose(data.site_xpos[tcp], kin.forward(q)[0], atol=1e-5)


def test_dh_parameters_are_ur16e():
    assert ur16e.D == (0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655)
    assert ur16e.A == (0.0, -0.4784, -0.36, 0.0, 0.0, 0.0)


def test_jacobian_matches_finite_differences():
    kin = ArmKinematics(*base_pose("left"))
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 6)
        J = kin.jacobian(q)
        eps = 1e-6
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = eps
            (p1, R1), (p0, R0) = kin.forward(q + dq), kin.forward(q - dq)
            np.testing.assert_allclose(J[:3, i], (p1 - p0) / (2 * eps), atol=1e-6)
            W = (R1 - R0) / (2 * eps) @ kin.forward(q)[1].T  # skew(omega)
            np.testing.assert_allclose(J[3:, i], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-6)


def test_ik_solves_reachable_targets_and_bounds_unreachable_ones():
    kin = ArmKinematics(*base_pose("right"))
    q_home = np.array([1.9941, 2.1182, 2.4402, 2.9059, 0.8701, 0.5672])
    result = kin.solve(q_home, np.array([0.1, 0.6, 0.15]), R_DOWN, max_iters=100)
    assert result.converged(1e-4, 1e-3)
    far = kin.solve(q_home, np.array([3.0, 3.0, 3.0]), R_DOWN, max_iters=100)
    assert not far.converged()
    assert np.all(np.isfinite(far.q)) and np.isfinite(far.pos_err_m)
    assert np.all(np.abs(far.q) <= 2 * np.pi + 1e-9)
