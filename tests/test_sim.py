"""MuJoCo model vs Pinocchio, and the replay's fall detection.

Conventions bridged here: MuJoCo's free joint has qpos (x, y, z, qw, qx, qy, qz) and qvel (v_world,
omega_body), qacc its time derivative; Pinocchio's free flyer has q (x, y, z, qx, qy, qz, qw) and
v = (v_body, omega_body), a = dv/dt, so a_lin = R^T dv_world/dt - omega x v_body; the base
generalised force is (R^T f_world, n_body) in Pinocchio and (f_world, n_body) in MuJoCo.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; must precede the first mujoco import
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


# ----------------------------------------------------------------------------------- replay
from sim_helpers import write_standing_plan

from unigait.io import PlanFileError
from unigait.sim.replay import PlanData, SimulationError, reference, simulate


@pytest.fixture(scope="module")
def standing_dir(kid13, tmp_path_factory):
    return write_standing_plan(kid13, tmp_path_factory.mktemp("plans") / "standing", duration=0.4)


def test_standing_replay_stays_up_and_tracks(standing_dir):
    """The static crouch with its static torques: stays up, the joints hold, and the ZMP measured
    from MuJoCo's contact forces is the CoM's ground projection (the plan's zmp)."""
    import json

    from unigait.cli import main

    assert main(["simulate", str(standing_dir), "--cycles", "2"]) == 0
    r = json.loads((standing_dir / "sim.json").read_text())
    assert r["stayed_up"] and r["fall"] is None
    assert r["simulated_s"] == pytest.approx(0.8, abs=2e-3)
    assert r["tracking"]["peak_rad"] < 1e-3
    assert r["zmp"]["samples"] > 700 and r["zmp"]["max_error_m"] < 2e-3
    assert r["slip"]["max_m"] < 1e-4
    assert abs(r["distance"]["walked_m"]) < 1e-3


def test_zero_torque_replay_is_a_fall(standing_dir):
    """No feed-forward and no feedback: the crouching robot collapses, and the replay says so."""
    r = simulate(standing_dir, cycles=2, gain_scale=0.0, torque_scale=0.0, write=False, verbose=False)
    assert not r["stayed_up"]
    assert 0.0 < r["fall"]["t"] < 0.8
    assert "torso" in r["fall"]["what"]


def test_feedback_alone_holds_the_crouch(standing_dir):
    """Without feed-forward, the PD gains alone keep the robot up (with a larger error): the gains
    are what the module docstring says they are, not zero."""
    r = simulate(standing_dir, cycles=1, torque_scale=0.0, write=False, verbose=False)
    assert r["stayed_up"]
    assert 1e-3 < r["tracking"]["peak_rad"] < 0.05


def test_reference_stitches_mirrored_cycles(kid13, rng):
    """Cycle 1 of the replay is cycle 0 mirrored: joints through mirror_q, y and the quaternion's
    x, z negated (R -> M R M), one step ahead, legs' contacts swapped."""
    N, n = 11, kid13.n
    t = np.linspace(0.0, 0.5, N)
    quat = rng.normal(size=(N, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    contact = np.array([["flat", "none"]] * N)
    plan = PlanData(Path("."), kid13, "cyclic", t, rng.normal(size=(N, 3)), quat, rng.normal(size=(N, n)),
                    rng.normal(size=(N, n)), np.zeros((N, n)), rng.normal(size=(N, n)), rng.normal(size=(N, 2)),
                    contact, "left", 0.2, 0.6)
    ref = reference(plan, cycles=3, dt=0.05)
    i0, i1, i2 = 3, 3 + 10, 3 + 20  # same phase in cycles 0, 1, 2
    assert np.allclose(ref.q[i1], kid13.mirror_q(ref.q[i0]))
    assert np.allclose(ref.tau[i1], kid13.mirror_q(ref.tau[i0]))
    assert np.allclose(ref.q[i2], ref.q[i0])
    assert np.allclose(ref.base_p[i1], ref.base_p[i0] * [1, -1, 1] + [0.2, 0, 0])
    assert np.allclose(ref.base_p[i2], ref.base_p[i0] + [0.4, 0, 0])
    assert np.allclose(ref.zmp[i1], ref.zmp[i0] * [1, -1] + [0.2, 0])
    M = np.diag([1.0, -1.0, 1.0])
    R0 = pin.Quaternion(*ref.base_quat[i0]).toRotationMatrix()
    R1 = pin.Quaternion(*ref.base_quat[i1]).toRotationMatrix()
    assert np.allclose(R1, M @ R0 @ M)
    assert list(ref.contact[i1]) == ["none", "flat"] and list(ref.contact[i2]) == ["flat", "none"]


def test_video_and_strip(kid13, tmp_path):
    """--video writes an animated GIF (one frame per 40 ms) and a strip of 8 side-view stills."""
    from PIL import Image

    from unigait.sim.render import WIDTH, RenderError

    d = write_standing_plan(kid13, tmp_path / "standing", duration=0.2)
    try:
        r = simulate(d, cycles=1, video=True, verbose=False)
    except RenderError as exc:
        pytest.skip(str(exc))
    gif, strip = Image.open(d / "sim.gif"), Image.open(d / "sim_strip.png")
    assert gif.n_frames == r["video"]["frames"] == 6  # t = 0, 40, ..., 160 ms and the final state
    assert strip.size == (8 * (WIDTH // 2), 360)
    px = np.asarray(strip.convert("L"), dtype=float)
    assert px.std() > 10, "the strip is blank"


def test_replay_errors_name_the_input(tmp_path):
    with pytest.raises(PlanFileError, match="plan.json"):
        simulate(tmp_path, cycles=1, write=False, verbose=False)
    with pytest.raises(SimulationError, match="cycles"):
        simulate(tmp_path, cycles=0, write=False, verbose=False)


def test_static_plan_replay(static_plan_dir):
    """One cycle of the solved static step: stays up, joints within 0.01 rad of the plan, no torque
    at its limit, the feet do not slide, and it is a fall without torques and gains.  (With the
    0.5 ms step used before, the swing leg's explicit PD damping diverged: hip pitch at its
    40 N m limit 6 % of the time, 0.019 rad peak error, 8.8 mm slip.)"""
    r = simulate(static_plan_dir, cycles=1, write=False, verbose=False)
    assert r["stayed_up"], r["fall"]
    assert r["tracking"]["peak_rad"] < 0.01  # measured 0.0023 rad
    assert r["torque"]["saturated_fraction"] == 0.0 and r["torque"]["peak_ratio"] < 0.5  # measured 24 %
    assert r["slip"]["max_m"] < 0.002  # measured 0.3 mm
    assert r["zmp"]["filtered_10ms"]["rms_error_m"] < 0.015  # measured 3.3 mm
    assert r["distance"]["ratio"] == pytest.approx(1.0, abs=0.05)
    assert r["model"]["timestep_s"] * r["model"]["damping_rate_per_s"] <= 1.2
    sw = r["swing"]
    assert sw["planned_min_clearance_m"] is not None and 0.0 < sw["planned_low_fraction"] < 1.0
    r0 = simulate(static_plan_dir, cycles=1, gain_scale=0.0, torque_scale=0.0, write=False, verbose=False)
    assert not r0["stayed_up"]


def test_timestep_follows_the_damping(kid13, static_plan_dir):
    """The step keeps the explicit PD damping stable: dt * lam_max(M^-1 Kd) <= 1.2 on the plan's
    postures, and lam_max is what a direct eigen-decomposition of MuJoCo's mass matrix gives (the
    diagonal estimate kd_i / M_ii, the rule the 0.5 ms step was checked with, is 4x too small)."""
    from unigait.errors import UnigaitError
    from unigait.sim.control import damping_rate, default_gains, stable_timestep
    from unigait.sim.replay import load_plan_data

    assert stable_timestep(100.0) == pytest.approx(5e-4)  # never above 0.5 ms
    assert stable_timestep(4500.0) == pytest.approx(2.5e-4)  # 4.5e3 * 1 ms / 1.2 -> 4 steps per ms
    assert stable_timestep(6000.0) == pytest.approx(2e-4)
    with pytest.raises(UnigaitError, match="step"):
        stable_timestep(1e6)
    plan = load_plan_data(static_plan_dir)
    kp, kd = default_gains(kid13)
    q = plan.q[::50]
    lam = damping_rate(kid13, kd, q)
    m = load_model(kid13, visuals=False)
    d = mujoco.MjData(m)
    direct, diagonal = 0.0, 0.0
    for qj in q:
        d.qpos[:] = 0.0
        d.qpos[3], d.qpos[7:] = 1.0, qj
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        if hasattr(d, "qM"):  # MuJoCo 3.x
            mujoco.mj_fullM(m, M, d.qM)
        else:  # MuJoCo 4
            mujoco.mj_fullM(m, d, M)
        direct = max(direct, np.linalg.eigvals(np.linalg.solve(M, np.diag(np.r_[np.zeros(6), kd]))).real.max())
        diagonal = max(diagonal, np.max(kd / np.diag(M)[6:]))
    assert lam == pytest.approx(direct, rel=1e-9)
    assert lam > 3 * diagonal
    assert 5e-4 * lam > 2.0  # the old step: unstable
    assert stable_timestep(lam) * lam <= 1.2


def test_swing_foot_on_the_floor_is_reported(kid13, tmp_path):
    """A plan whose 'swing' foot stands on the floor (the standing crouch with the right foot
    declared off the ground): the replay reports the planned clearance (0) and the foot hitting
    the floor from the start, with an event naming it."""
    import json

    d = write_standing_plan(kid13, tmp_path / "standing", duration=0.2)
    plan = json.loads((d / "plan.json").read_text())
    plan["phases"][0]["contact"]["right"] = "none"
    (d / "plan.json").write_text(json.dumps(plan))
    r = simulate(d, cycles=1, write=False, verbose=False)
    sw = r["swing"]
    assert abs(sw["planned_min_clearance_m"]) < 1e-6 and sw["planned_low_fraction"] == 1.0
    assert sw["first_hit_t"] < 0.01 and sw["hit_s"] > 0.15
    assert sw["peak_force_N"] > 0.3 * kid13.total_mass * 9.81
    assert any("right swing foot hits the floor" in e["what"] for e in r["events"])


def test_static_plan_reference_is_continuous(static_plan_dir):
    """The stitched reference has no jump where one cycle ends and the mirrored next begins."""
    from unigait.sim.replay import load_plan_data

    plan = load_plan_data(static_plan_dir)
    ref = reference(plan, cycles=2, dt=0.0005)
    k = round(plan.period / 0.0005)
    for x, tol in ((ref.q, 1e-3), (ref.base_p, 1e-3)):
        step = np.abs(x[k + 1] - x[k]).max()
        typical = np.abs(np.diff(x[:k], axis=0)).max()
        assert step < typical + tol


def test_walk_replay_ends_standing(walk_plan_dir):
    """The whole walk (start, one cyclic step, stop) replayed and held for 2 s: stays up, walks its
    planned distance, and ends standing still on both feet."""
    r = simulate(walk_plan_dir, write=False, verbose=False)
    assert r["stayed_up"], r["fall"]
    assert r["distance"]["ratio"] == pytest.approx(1.0, abs=0.05)
    assert r["slip"]["max_m"] < 0.002 and r["torque"]["saturated_fraction"] == 0.0
    f = r["final"]
    assert f["tilt_rad"] < 0.02 and abs(f["height_error_m"]) < 0.005 and f["base_speed_mps"] < 0.005
    weight = 11.2 * 9.81
    assert min(f["fz_N"]) > 0.3 * weight and sum(f["fz_N"]) == pytest.approx(weight, rel=0.05)


def test_kick_replay_passes_the_ball(kick_plan_dir):
    """The kick replayed: stays up, the kicking toe reaches the ball's x at the planned instant at
    the planned speed (within 5 mm and 10 %), and where the plan has it (within 5 mm)."""
    r = simulate(kick_plan_dir, write=False, verbose=False)
    assert r["stayed_up"], r["fall"]
    k, me, pl = r["kick"], r["kick"]["measured"], r["kick"]["planned"]
    assert abs(pl["offset_at_t_ball_m"][0]) < 1e-4  # the plan: toe at the ball's x at t4
    assert abs(me["offset_at_t_ball_m"][0]) < 0.005
    assert me["speed_x_mps"] == pytest.approx(k["speed_planned_mps"], rel=0.1)
    assert np.linalg.norm(np.subtract(me["at_t_ball_m"], pl["at_t_ball_m"])) < 0.005
    assert me["crossing_t"] == pytest.approx(k["t_ball"], abs=0.01)
    assert r["final"]["tilt_rad"] < 0.02 and min(r["final"]["fz_N"]) > 30.0


@pytest.mark.slow
def test_dynamic_preset_walks_ten_cycles(tmp_path):
    """Issue 6: the dynamic preset (0.4 m/s) walks 10 mirrored cycles and stays up.  It fell at
    t = 1.5 s while the planner let the swing toe graze the floor (clearance bound 0); the plan
    now keeps every swing-sole corner ``swing_clearance`` above the ground in mid-swing."""
    from unigait.cli import main

    out = tmp_path / "dynamic"
    assert main(["plan", "cyclic", "--preset", "dynamic", "--quiet", "--no-report", "--out", str(out)]) == 0
    r = simulate(out, cycles=10, write=False, verbose=False)
    assert r["stayed_up"], r.get("fall")
    assert r["distance"]["ratio"] == pytest.approx(1.0, abs=0.05)
    assert r["slip"]["max_m"] < 0.005 and r["torque"]["saturated_fraction"] == 0.0
