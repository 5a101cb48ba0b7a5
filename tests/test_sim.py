"""MuJoCo model vs Pinocchio, and the replay's fall detection.

Conventions bridged here: MuJoCo's free joint has qpos (x, y, z, qw, qx, qy, qz) and qvel (v_world,
omega_body), qacc its time derivative; Pinocchio's free flyer has q (x, y, z, qx, qy, qz, qw) and
v = (v_body, omega_body), a = dv/dt, so a_lin = R^T dv_world/dt - omega x v_body; the base
generalised force is (R^T f_world, n_body) in Pinocchio and (f_world, n_body) in MuJoCo.
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pin = pytest.importorskip("pinocchio")

from pin_helpers import joint_permutation, pin_model

from unigait.sim.mjcf import build_mjcf, load_model


def _states(robot, rng, k):
    """k random states (MuJoCo convention) with the joints inside their limits, base 5 m up."""
    out = []
    lo, hi = robot.lower, robot.upper
    for _ in range(k):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)  # w x y z
        q = lo + (hi - lo) * rng.uniform(0.05, 0.95, size=robot.n)
        qpos = np.concatenate([rng.normal(scale=0.3, size=2), [5.0], quat, q])
        out.append((qpos, rng.normal(size=6 + robot.n), rng.normal(size=6 + robot.n)))
    return out


def _to_pin(qpos, qvel, qacc, perm):
    quat_wxyz = qpos[3:7]
    R = pin.Quaternion(*quat_wxyz).toRotationMatrix()  # Quaternion(w, x, y, z)
    q = np.concatenate([qpos[:3], quat_wxyz[1:], quat_wxyz[:1], qpos[7:][perm]])
    v_body, w = R.T @ qvel[:3], qvel[3:6]
    v = np.concatenate([v_body, w, qvel[6:][perm]])
    a_lin = R.T @ qacc[:3] - np.cross(w, v_body)
    a = np.concatenate([a_lin, qacc[3:6], qacc[6:][perm]])
    return q, v, a, R


@pytest.fixture(scope="module")
def models(kid13):
    m = load_model(kid13, visuals=False)
    pm, pd = pin_model(kid13.urdf.path)
    return m, mujoco.MjData(m), pm, pd, joint_permutation(pm, kid13.joint_names)


def test_mass_and_com_agree(kid13, models, rng):
    m, d, pm, pd, perm = models
    assert abs(m.body_subtreemass[1] - pin.computeTotalMass(pm)) < 1e-9
    assert abs(m.body_subtreemass[1] - kid13.total_mass) < 1e-9
    worst = 0.0
    for qpos, qvel, qacc in _states(kid13, rng, 20):
        d.qpos[:] = qpos
        mujoco.mj_forward(m, d)
        q, *_ = _to_pin(qpos, qvel, qacc, perm)
        worst = max(worst, np.linalg.norm(d.subtree_com[1] - pin.centerOfMass(pm, pd, q)))
    assert worst < 1e-9, f"CoM differs by {worst} m"


def test_inverse_dynamics_agree(kid13, models, rng):
    """mj_inverse (no contacts: base 5 m up, joints inside their limits) against rnea."""
    m, d, pm, pd, perm = models
    worst = 0.0
    for qpos, qvel, qacc in _states(kid13, rng, 50):
        d.qpos[:], d.qvel[:], d.qacc[:] = qpos, qvel, qacc
        mujoco.mj_inverse(m, d)
        assert d.nefc == 0, "a contact or joint-limit constraint is active: the comparison needs none"
        q, v, a, R = _to_pin(qpos, qvel, qacc, perm)
        tau = pin.rnea(pm, pd, q, v, a)
        mj = np.concatenate([R.T @ d.qfrc_inverse[:3], d.qfrc_inverse[3:6], d.qfrc_inverse[6:][perm]])
        worst = max(worst, np.max(np.abs(mj - tau)) / max(1.0, np.max(np.abs(tau))))
    assert worst < 1e-9, f"inverse dynamics differ by {worst} (relative)"


def test_mjcf_structure(kid13):
    """Only soles collide (with the floor), joints are limited, actuators clip at the efforts."""
    m = load_model(kid13, friction=0.45)
    colliding = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(m.ngeom)
                 if m.geom_contype[g] or m.geom_conaffinity[g]]
    assert sorted(colliding) == ["floor", "left_sole", "right_sole"]
    g = m.geom("left_sole").id
    assert m.geom_friction[g, 0] == pytest.approx(0.45)
    assert np.allclose(m.jnt_range[1:], np.column_stack([kid13.lower, kid13.upper]))
    assert np.allclose(m.actuator_forcerange, np.column_stack([-kid13.effort, kid13.effort]))
    # the sole box's bottom face is the sole plane (the site at the spec's sole centre), and the
    # box is the spec's rectangle
    d = mujoco.MjData(m)
    d.qpos[3:7] = [0.9, 0.1, -0.2, 0.3]
    d.qpos[7:] = (kid13.lower + kid13.upper) / 2
    mujoco.mj_kinematics(m, d)
    for side in ("left", "right"):
        sole = kid13.legs[side].sole
        site = m.site(f"{side}_sole_site").id
        Rs, ps = d.site_xmat[site].reshape(3, 3), d.site_xpos[site]
        local = (_box_corners(m, d, f"{side}_sole") - ps) @ Rs  # corners in the sole frame
        assert np.min(local[:, 2]) == pytest.approx(0.0, abs=1e-12)
        assert np.max(local[:, 0]) - np.min(local[:, 0]) == pytest.approx(sole.length)
        assert np.max(local[:, 1]) - np.min(local[:, 1]) == pytest.approx(sole.width)


def _box_corners(m, d, name):
    g = m.geom(name).id
    h = m.geom_size[g]
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return d.geom_xpos[g] + (signs * h) @ d.geom_xmat[g].reshape(3, 3).T


def test_bad_friction_is_named(kid13):
    from unigait.errors import RobotSpecError

    with pytest.raises(RobotSpecError, match="friction"):
        build_mjcf(kid13, friction=0.0)
    with pytest.raises(RobotSpecError, match="kp"):
        build_mjcf(kid13, kp=np.ones(3))
