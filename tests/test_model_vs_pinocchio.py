"""The symbolic model (CasADi) against Pinocchio's numeric algorithms, on random states.

Two robots: the bundled kid13 and a random branching tree with oblique axes, rotated origins and
inertias, a fixed and a prismatic joint (nothing in the model was tuned for it).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from pin_helpers import joint_permutation, pin_model, random_state
from unigait.model import rbd
from unigait.model.model import SymbolicModel
from unigait.model.spatial import quat_to_matrix
from unigait.robot.tree import build_tree
from unigait.robot.urdf import load_urdf
from urdf_factory import random_tree_urdf

N_STATES = 100
RTOL = 1e-9


def close(ours, theirs, what):
    ours, theirs = np.asarray(ours, float), np.asarray(theirs, float)
    scale = max(1.0, float(np.max(np.abs(theirs))))
    err = float(np.max(np.abs(ours - theirs)))
    assert err <= RTOL * scale, f"{what}: max error {err:.3e} (scale {scale:.3e})"


class TreeFunctions:
    """CasADi functions of the rigid-body algorithms on a bare tree, Pinocchio calling convention."""

    def __init__(self, tree):
        n = len(tree.joint_names)
        qp, v, a = ca.SX.sym("q", 7 + n), ca.SX.sym("v", 6 + n), ca.SX.sym("a", 6 + n)
        R_b, p_b, q = quat_to_matrix(qp[3:7]), qp[0:3], qp[7:]
        poses = rbd.body_poses(tree, R_b, p_b, q)
        self.rnea = ca.Function("rnea", [qp, v, a], [rbd.rnea(tree, R_b, q, v, a)])
        zero = ca.DM.zeros(6 + n)
        M = ca.jacobian(rbd.rnea(tree, R_b, q, zero, a, gravity=0.0), a)
        self.crba = ca.Function("crba", [qp], [ca.substitute(M, a, zero)])
        self.poses = ca.Function("poses", [qp], [ca.horzcat(*[R for R, _ in poses]), ca.horzcat(*[p for _, p in poses])])
        self.com = ca.Function("com", [qp], [rbd.center_of_mass(tree, poses)])
        self.jac = {
            i: ca.Function("J", [qp], [ca.jacobian(rbd.point_twist_world(tree, i, ca.DM.zeros(3), R_b, q, v), v)])
            for i in range(1, len(tree.bodies))
        }


@pytest.fixture(scope="module", params=["kid13", "random_tree"])
def setup(request, tmp_path_factory):
    if request.param == "kid13":
        from unigait.robot import load_robot

        robot = load_robot("kid13")
        tree, path = robot.tree, robot.urdf.path
    else:
        path = random_tree_urdf(tmp_path_factory.mktemp("urdf") / "tree.urdf", seed=7)
        urdf = load_urdf(path)
        planned = tuple(j.name for j in urdf.joints if j.type != "fixed")
        tree = build_tree(urdf, planned, {})
    model, data = pin_model(path)
    return tree, TreeFunctions(tree), model, data, joint_permutation(model, tree.joint_names)


def to_pin(x6n, perm):
    return np.concatenate([x6n[:6], x6n[6:][perm]])


def test_rnea_crba_com_placements_jacobians(setup, rng):
    tree, fn, model, data, perm = setup
    n = len(tree.joint_names)
    for _ in range(N_STATES):
        q, v, a = random_state(rng, n)
        qpin = np.concatenate([q[:7], q[7:][perm]])
        vpin, apin = to_pin(v, perm), to_pin(a, perm)
        close(to_pin(np.array(fn.rnea(q, v, a)).ravel(), perm), pin.rnea(model, data, qpin, vpin, apin), "rnea")
        M = np.array(fn.crba(q))
        Mp = pin.crba(model, data, qpin)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        P = np.eye(6 + n)[np.concatenate([np.arange(6), 6 + perm])]
        close(P @ M @ P.T, Mp, "crba")
        close(np.array(fn.com(q)).ravel(), pin.centerOfMass(model, data, qpin), "com")
        pin.framesForwardKinematics(model, data, qpin)
        pin.computeJointJacobians(model, data, qpin)
        Rs, ps = np.array(fn.poses(q)[0]), np.array(fn.poses(q)[1])
        for i, b in enumerate(tree.bodies):
            fid = model.getFrameId(b.name)
            close(Rs[:, 3 * i : 3 * i + 3], data.oMf[fid].rotation, f"rotation of {b.name}")
            close(ps[:, i], data.oMf[fid].translation, f"position of {b.name}")
            if i in fn.jac:
                J = np.array(fn.jac[i](q))
                Jp = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
                close(J @ P.T, Jp, f"jacobian of {b.name}")


def test_gravity_is_one_constant(setup):
    from unigait.constants import GRAVITY

    tree, fn, model, data, perm = setup
    assert np.allclose(model.gravity.linear, [0, 0, -GRAVITY])
    n = len(tree.joint_names)
    q = np.concatenate([np.zeros(3), [0, 0, 0, 1], np.zeros(n)])
    f = np.array(fn.rnea(q, np.zeros(6 + n), np.zeros(6 + n))).ravel()
    mass = sum(b.mass for b in tree.bodies)
    assert f[2] == pytest.approx(mass * GRAVITY, rel=1e-12)


def test_symbolic_model_functions_match_tree_functions(kid13, rng):
    """SymbolicModel's public functions are the same algorithms (spot check on kid13)."""
    sm = SymbolicModel(kid13)
    model, data = pin_model(kid13.urdf.path)
    perm = joint_permutation(model, kid13.joint_names)
    for _ in range(10):
        q, v, a = random_state(rng, kid13.n)
        qpin = np.concatenate([q[:7], q[7:][perm]])
        close(to_pin(np.array(sm.rnea_function(q, v, a)).ravel(), perm),
              pin.rnea(model, data, qpin, to_pin(v, perm), to_pin(a, perm)), "rnea")
        close(np.array(sm.com_function(q)).ravel(), pin.centerOfMass(model, data, qpin), "com")
        Mp = pin.crba(model, data, qpin)
        P = np.eye(6 + kid13.n)[np.concatenate([np.arange(6), 6 + perm])]
        close(P @ np.array(sm.mass_matrix_function(q)) @ P.T, np.triu(Mp) + np.triu(Mp, 1).T, "crba")
