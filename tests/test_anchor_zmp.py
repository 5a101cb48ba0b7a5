"""Anchor-foot base pose, contact wrench and ZMP, checked against Pinocchio and finite differences."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from pin_helpers import joint_permutation, pin_model
from unigait.constants import GRAVITY
from unigait.model.anchor import anchor_base_motion, flat_sole_pose
from unigait.model.contact import total_contact_wrench, zmp
from unigait.model.model import SymbolicModel
from unigait.model.spatial import matrix_to_quat


@pytest.fixture(scope="module")
def fns(kid13):
    sm = SymbolicModel(kid13)
    n = kid13.n
    q, dq, ddq = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("ddq", n)
    anchor = ca.SX.sym("anchor", 3)  # x, y, yaw of the sole centre
    out = {}
    for side in ("left", "right"):
        R_s, p_s = flat_sole_pose(anchor[0], anchor[1], anchor[2])
        R_b, p_b, v, a = anchor_base_motion(sm, side, R_s, p_s, q, dq, ddq)
        poses = sm.body_poses(R_b, p_b, q)
        Rf, pf = sm.sole_frame(side, poses)
        tau = sm.rnea(R_b, q, v, a)
        F, M = total_contact_wrench(R_b, p_b, tau[:6])
        out[side] = ca.Function(
            "anchor_" + side, [q, dq, ddq, anchor],
            [ca.reshape(R_b, 9, 1), p_b, v, a, ca.reshape(Rf, 9, 1), pf, F, M, zmp(F, M), sm.com(R_b, p_b, q)],
        )
    return sm, out


def joint_motion(rng, n):
    q0 = rng.uniform(-0.4, 0.4, n)
    dq0 = rng.normal(scale=1.0, size=n)
    ddq0 = rng.normal(scale=3.0, size=n)
    jerk = rng.normal(scale=5.0, size=n)
    q = lambda t: q0 + dq0 * t + ddq0 * t**2 / 2 + jerk * t**3 / 6
    dq = lambda t: dq0 + ddq0 * t + jerk * t**2 / 2
    ddq = lambda t: ddq0 + jerk * t
    return q, dq, ddq


def ev(f, t, motion, anchor):
    q, dq, ddq = motion
    return [np.array(x).ravel() for x in f(q(t), dq(t), ddq(t), anchor)]


@pytest.mark.parametrize("side", ["left", "right"])
def test_anchor_sole_stays_put(fns, kid13, rng, side):
    _, f = fns
    for _ in range(50):
        motion = joint_motion(rng, kid13.n)
        anchor = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-np.pi, np.pi)])
        for t in (0.0, 0.1, 0.37):
            Rb, pb, v, a, Rf, pf, *_ = ev(f[side], t, motion, anchor)
            R_target = np.array(ca.DM(flat_sole_pose(*anchor)[0]))
            assert np.allclose(Rf.reshape(3, 3, order="F"), R_target, atol=1e-12)
            assert np.allclose(pf, [anchor[0], anchor[1], 0.0], atol=1e-12)


@pytest.mark.parametrize("side", ["left", "right"])
def test_anchor_velocity_and_acceleration_match_finite_differences(fns, kid13, rng, side):
    _, f = fns
    h = 1e-5
    for _ in range(20):
        motion = joint_motion(rng, kid13.n)
        anchor = np.array([0.1, -0.2, 0.3])
        t = 0.2
        Rb, pb, v, a, *_ = ev(f[side], t, motion, anchor)
        Rb = Rb.reshape(3, 3, order="F")
        Rp, pp, vp, *_ = ev(f[side], t + h, motion, anchor)
        Rm, pm, vm, *_ = ev(f[side], t - h, motion, anchor)
        Rp, Rm = Rp.reshape(3, 3, order="F"), Rm.reshape(3, 3, order="F")
        np.testing.assert_allclose(v[:3], Rb.T @ (pp - pm) / (2 * h), atol=1e-7)
        W = Rb.T @ (Rp - Rm) / (2 * h)
        np.testing.assert_allclose(v[3:6], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-7)
        np.testing.assert_allclose(a[:6], (vp[:6] - vm[:6]) / (2 * h), atol=1e-6)


@pytest.mark.parametrize("side", ["left", "right"])
def test_anchor_foot_has_zero_velocity_and_acceleration_in_pinocchio(fns, kid13, rng, side):
    """Independent check: Pinocchio, fed the base motion, sees the anchor foot frame at rest."""
    _, f = fns
    model, data = pin_model(kid13.urdf.path)
    perm = joint_permutation(model, kid13.joint_names)
    fid = model.getFrameId(kid13.legs[side].foot_link)
    for _ in range(20):
        motion = joint_motion(rng, kid13.n)
        Rb, pb, v, a, *_ = ev(f[side], 0.15, motion, np.array([0.3, 0.1, -0.5]))
        qp = np.concatenate([pb, matrix_to_quat(Rb.reshape(3, 3, order="F")), motion[0](0.15)[perm]])
        vp = np.concatenate([v[:6], v[6:][perm]])
        ap = np.concatenate([a[:6], a[6:][perm]])
        pin.forwardKinematics(model, data, qp, vp, ap)
        assert np.allclose(pin.getFrameVelocity(model, data, fid, pin.LOCAL).vector, 0, atol=1e-10)
        assert np.allclose(pin.getFrameAcceleration(model, data, fid, pin.LOCAL).vector, 0, atol=1e-9)


def test_zmp_of_robot_standing_still_is_com_projection(fns, kid13, rng):
    _, f = fns
    zero = np.zeros(kid13.n)
    for _ in range(30):
        q = rng.uniform(-0.3, 0.3, kid13.n)
        anchor = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3)])
        *_, F, M, z, com = [np.array(x).ravel() for x in f["left"](q, zero, zero, anchor)]
        np.testing.assert_allclose(F, [0, 0, kid13.total_mass * GRAVITY], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(z, com[:2], atol=1e-12)


def test_total_contact_force_is_rate_of_momentum(fns, kid13, rng):
    """F = m (c'' + g e_z), with c'' from Pinocchio's CoM acceleration."""
    _, f = fns
    model, data = pin_model(kid13.urdf.path)
    perm = joint_permutation(model, kid13.joint_names)
    for _ in range(20):
        motion = joint_motion(rng, kid13.n)
        Rb, pb, v, a, _, _, F, M, z, com = ev(f["right"], 0.0, motion, np.array([0.0, 0.0, 0.2]))
        qp = np.concatenate([pb, matrix_to_quat(Rb.reshape(3, 3, order="F")), motion[0](0.0)[perm]])
        pin.centerOfMass(model, data, qp, np.concatenate([v[:6], v[6:][perm]]),
                         np.concatenate([a[:6], a[6:][perm]]))
        np.testing.assert_allclose(F, kid13.total_mass * (data.acom[0] + [0, 0, GRAVITY]), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(com, data.com[0], atol=1e-12)
