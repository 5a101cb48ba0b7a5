"""The replay's joint controller and the integration step it needs.

Every planned joint is driven by feed-forward plus PD, ``tau = clip(tau_plan + kp (q_plan - q) +
kd (dq_plan - dq), -effort, effort)``, with gains that are the robot's, the same for every gait:

    kp_i = effort_i / E_SAT        (the PD alone reaches the joint's torque limit at E_SAT = 0.1 rad)
    kd_i = 2 sqrt(kp_i I_i)        (critically damped for I_i, the inertia the joint moves when the
                                    rest of the robot is held: the diagonal of the joint-space
                                    mass matrix at the zero posture)

MuJoCo's ``Euler`` integrator is semi-implicit: the actuators' damping ``-kd dq`` is explicit.  A
mode of the free-floating robot with damping rate ``lam`` (an eigenvalue of ``M(q)^-1 Kd``,
``Kd = diag(0_6, kd)``) and stiffness ``w^2`` stays stable only while ``dt lam < 2 - (w dt)^2 / 2``
(about 1.9 here).  The diagonal ``kd_i / I_i`` badly underestimates ``lam``: the distal joints of a
chain see a much smaller effective inertia than ``M_ii``.  For kid13 over the cyclic presets,
``lam`` reaches 4.5e3 1/s, so the 0.5 ms step used before gave ``dt lam = 2.27``: the swing leg's
damping mode diverged into a millisecond chatter that saturated the hip pitch at 40 N m with
1e-4 rad of position error, bounced the stance sole (0 to 420 N) and made the feet slip.
Contacts do not raise ``lam``: a constraint only removes directions, the constrained inverse
inertia is below ``M^-1`` (in the positive semi-definite order).

:func:`stable_timestep` therefore picks the step from the plan's own postures: the largest
``dt = 1 ms / k`` (k = 2, 3, ...; a whole number of steps per 1 kHz sample) with
``dt lam_max <= DAMPING_STEP``.  It is a property of the numerical integration, not of the
physics (the same gains and contact parameters for every gait).
"""

from __future__ import annotations

import math

import numpy as np

from unigait.errors import UnigaitError
from unigait.robot import Robot
from unigait.sim.mjcf import load_model

E_SAT = 0.1  # [rad] PD error at which the feedback alone reaches the torque limit
DAMPING_STEP = 1.2  # largest dt * lam_max accepted (explicit damping is unstable near 1.9)
SAMPLE_S = 0.001  # [s] the replay records at 1 kHz: the step divides this
MAX_SUBSTEPS = 50  # a step below SAMPLE_S / MAX_SUBSTEPS (20 us) is refused


def _full_mass_matrix(m, d) -> np.ndarray:
    import mujoco

    M = np.zeros((m.nv, m.nv))
    if hasattr(d, "qM"):  # MuJoCo 3.x: mj_fullM(m, dst, qM)
        mujoco.mj_fullM(m, M, d.qM)
    else:  # MuJoCo 4: mj_fullM(m, d, dst)
        mujoco.mj_fullM(m, d, M)
    return M


def default_gains(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Joint PD gains kp (n,) [N m/rad], kd (n,) [N m s/rad] of ``robot`` (see the module docstring)."""
    import mujoco

    m = load_model(robot, visuals=False)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    inertia = np.diag(_full_mass_matrix(m, d))[6:]
    effort = np.where(np.isfinite(robot.effort), robot.effort, 100.0)
    kp = effort / E_SAT
    return kp, 2.0 * np.sqrt(kp * inertia)


def damping_rate(robot: Robot, kd: np.ndarray, postures: np.ndarray) -> float:
    """Largest eigenvalue [1/s] of ``M(q)^-1 diag(0_6, kd)`` of the free-floating robot over the
    joint postures (k, n) [rad] (the base orientation does not change it)."""
    import mujoco

    m = load_model(robot, visuals=False)
    d = mujoco.MjData(m)
    root = np.sqrt(np.concatenate([np.zeros(6), np.asarray(kd, dtype=float)]))
    worst = 0.0
    for q in np.atleast_2d(postures):
        d.qpos[:] = 0.0
        d.qpos[3] = 1.0
        d.qpos[7:] = q
        mujoco.mj_forward(m, d)
        M = _full_mass_matrix(m, d)
        A = root[:, None] * np.linalg.solve(M, np.diag(root))  # similar to M^-1 Kd, symmetric
        worst = max(worst, float(np.linalg.eigvalsh((A + A.T) / 2).max()))
    return worst


def stable_timestep(rate: float) -> float:
    """The integration step [s] for a damping rate ``rate`` [1/s] (see the module docstring)."""
    k = max(2, math.ceil(rate * SAMPLE_S / DAMPING_STEP - 1e-9))
    if k > MAX_SUBSTEPS:
        raise UnigaitError(f"the PD damping (rate {rate:.3g} 1/s) would need a MuJoCo step below "
                           f"{1e6 * SAMPLE_S / MAX_SUBSTEPS:.0f} us")
    return SAMPLE_S / k
