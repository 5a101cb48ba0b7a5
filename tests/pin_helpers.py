"""Pinocchio counterparts of unigait's models, for the checks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from unigait.constants import GRAVITY


def pin_model(urdf_path) -> tuple[pin.Model, pin.Data]:
    model = pin.buildModelFromUrdf(str(urdf_path), pin.JointModelFreeFlyer())
    model.gravity = pin.Motion(np.array([0, 0, -GRAVITY]), np.zeros(3))
    return model, model.createData()


def joint_permutation(model: pin.Model, names) -> np.ndarray:
    """perm such that q_pin_joints = q_ours[perm] (1-dof joints only)."""
    pin_names = [model.names[i] for i in range(2, model.njoints)]
    return np.array([list(names).index(n) for n in pin_names])


def random_state(rng, n, scale=1.0):
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    q = np.concatenate([rng.normal(scale=0.3, size=3), quat, rng.uniform(-scale, scale, size=n)])
    v = rng.normal(size=6 + n)
    a = rng.normal(size=6 + n)
    return q, v, a
