"""Start, stop, whole walk and kick: schedules, the pieces' world transforms, bad input."""

from __future__ import annotations

import re

import numpy as np
import pytest

from unigait.cli import main
from unigait.errors import ParameterError
from unigait.gait.kick import EVENTS, check_kick, kick_schedule
from unigait.gait.params import KickParams, WalkParams, make_params
from unigait.gait.schedule import Contact
from unigait.gait.sequence import start_schedule, stop_schedule
from unigait.solution import Samples
from unigait.walk import mirror_phase, mirror_samples, shift_phase


@pytest.fixture
def walk():
    return make_params("paper-walk", model=WalkParams)


def test_start_schedule_ends_at_the_cyclic_toe_off(kid13, walk):
    s = start_schedule(kid13, walk)
    kinds = [ph.kind for ph in s.phases]
    assert kinds[0] == "shift" and kinds[-1] == "ds_toe"
    assert kinds.count("ssp_rise") == 2  # start step and transition step
    first, last = s.phases[0], s.phases[-1]
    assert all(c is Contact.FLAT for c in first.contact.values())
    assert first.footholds["left"].x == first.footholds["right"].x == 0.0  # standing side by side
    # at the end: stance (left) flat at start_step + step_length, the right foot on its toe one step behind
    assert last.anchor == "left" and last.contact["right"] is Contact.TOE
    assert last.footholds["left"].x == pytest.approx(walk.start_step + walk.step_length)
    assert last.footholds["left"].x - last.footholds["right"].x == pytest.approx(walk.step_length)
    assert s.t1 == pytest.approx(walk.shift_time + 2 * walk.period)


def test_stop_schedule_ends_standing(kid13, walk):
    s = stop_schedule(kid13, walk, stance="right", x=1.0)
    last = s.phases[-1]
    assert last.kind == "ds_flat" and all(c is Contact.FLAT for c in last.contact.values())
    assert last.footholds["left"].x == last.footholds["right"].x == pytest.approx(1.0 + walk.stop_step)
    assert s.phases[0].kind == "ssp_rise" and s.phases[0].contact["left"] is Contact.NONE  # the rear foot first
    assert last.duration == pytest.approx(walk.settle_time)


def test_kick_schedule_has_the_seven_instants(kid13):
    p = make_params("paper-kick", model=KickParams)
    s = kick_schedule(kid13, p)
    assert list(s.events) == list(EVENTS)
    assert [ph.name for ph in s.phases] == ["shift", "lift", "swing", "brake", "return", "back"]
    assert s.swing == "left"  # the ball is on the left foot's line
    assert all(ph.contact["left"] is Contact.NONE for ph in s.phases[1:5])
    assert s.to_dict()["ball"]["position"] == [0.02, 0.065, 0.0]


@pytest.mark.parametrize("over, match", [
    ({"ball_x": 0.3, "follow_through": 0.2}, r"ball_x \+ follow_through .* out of the kicking leg's reach"),
    ({"kick_speed": 4.9}, r"kick_speed = 4.9 m/s is more than the joint velocity limits"),
    ({"ball_y": 0.2}, r"ball_y = 0.2 m is off the kicking foot's line"),
])
def test_kick_out_of_reach_is_refused(kid13, over, match):
    p = make_params("paper-kick", model=KickParams, overrides=over)
    with pytest.raises(ParameterError, match=match):
        check_kick(kid13, p)


@pytest.mark.parametrize("args, match", [
    (["plan", "walk", "--steps", "0"], r"steps: .*greater than or equal to 1"),
    (["plan", "start", "--set", "start_step=0.5"], r"start_step"),
    (["plan", "walk", "--set", "stop_step=0.31"], r"stop_step"),
    (["plan", "kick", "--set", "kick_speed=4.9"], r"kick_speed = 4.9 m/s is more than the joint velocity limits"),
    (["plan", "kick", "--set", "ball_x=0.3", "--set", "follow_through=0.2"], r"out of the kicking leg's reach"),
])
def test_bad_walk_input_exits_2_before_solving(tmp_path, capsys, args, match):
    out = tmp_path / "never"
    assert main([*args, "--out", str(out)]) == 2
    assert re.search(match, capsys.readouterr().err)
    assert not out.exists()


def test_mirror_and_shift_of_a_phase_keep_points_inside(kid13, walk):
    ph = start_schedule(kid13, walk).phases[1]  # single support on the left foot
    inside = ph.footholds["left"]
    m = shift_phase(mirror_phase(ph), 0.5, 0.3, "c2.")
    assert m.name == "c2." + ph.name and m.t0 == pytest.approx(ph.t0 + 0.5)
    assert m.anchor == "right" and m.contact["left"] is ph.contact["right"]
    p = np.array([inside.x + 0.3, -inside.y])  # the mirrored, shifted foot centre
    assert np.all(m.polygon.A @ p <= m.polygon.b + 1e-12)
    assert np.any(m.polygon.A @ (p + [0.0, 0.2]) > m.polygon.b)  # 20 cm to the side is outside


def test_mirroring_samples_twice_is_the_identity(kid13, rng):
    K, n = 5, kid13.n
    q = rng.normal(size=(K, n))
    quat = rng.normal(size=(K, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    quat[quat[:, 3] < 0] *= -1
    S = Samples(np.arange(K) * 0.1, ["x"] * K, q, q + 1, q + 2, q + 3, rng.normal(size=(K, 3)), quat,
                rng.normal(size=(K, 2)), rng.normal(size=(K, 3)),
                {"left": rng.normal(size=(K, 6)), "right": rng.normal(size=(K, 6))})
    M = mirror_samples(kid13, S)
    assert np.allclose(M.base_p[:, 1], -S.base_p[:, 1]) and np.allclose(M.q, kid13.mirror_q(S.q))
    assert np.allclose(M.wrench["left"][:, 1], -S.wrench["right"][:, 1])  # fy flips, feet swap
    assert np.allclose(M.wrench["left"][:, 4], S.wrench["right"][:, 4])  # my (about y) keeps its sign
    MM = mirror_samples(kid13, M)
    for a, b in ((MM.q, S.q), (MM.tau, S.tau), (MM.base_p, S.base_p), (MM.base_quat, S.base_quat),
                 (MM.zmp, S.zmp), (MM.wrench["left"], S.wrench["left"])):
        assert np.allclose(a, b)


# ---------------------------------------------------------------------------- a solved walk
def test_walk_plan_passes_and_its_joins_hold(walk_plan_dir, kid13):
    """The pieces meet in angle, rate and acceleration (the joins are linear equalities, held to
    the solver's precision) and the whole walk passes the independent verifier.  After one cyclic
    step the stop gait is the mirror image of the one solved from the step's start state: that
    join holds to the precision of the step's periodicity rows (IPOPT's constr_viol_tol, 1e-8)."""
    import json

    from unigait import io
    from unigait.spline import QuarticSpline

    plan = io.read_plan(walk_plan_dir)
    assert plan["verification"]["pass"] is True
    assert plan["gait"]["pieces"] == ["start", "c1", "stop"]
    pieces = json.loads((walk_plan_dir / "solution.json").read_text())["pieces"]
    ev = {}
    for pc in pieces:
        sp, C = QuarticSpline.from_dict(pc["joints"])
        ev[pc["name"]] = lambda t, d, sp=sp, C=C: sp.evaluate(C, np.array([t]), d)[0]
    c1 = next(pc for pc in pieces if pc["name"] == "c1")
    start = next(pc for pc in pieces if pc["name"] == "start")
    stop = next(pc for pc in pieces if pc["name"] == "stop")
    assert not c1["mirrored"] and stop["mirrored"]
    for d in range(3):
        assert np.max(np.abs(ev["start"](start["t1"], d) - ev["c1"](c1["t0"], d))) < 1e-9
        assert np.max(np.abs(ev["c1"](c1["t1"], d) - kid13.mirror_q(ev["stop"](stop["t0"], d)))) < 1e-8
    # the trajectory file is continuous across the joins: no jump larger than the motion makes
    traj = io.read_trajectory(walk_plan_dir / "trajectory.csv", plan["robot"]["joint_names"])
    q = np.column_stack([traj[f"q_{n}"] for n in plan["robot"]["joint_names"]])
    steps = np.abs(np.diff(q, axis=0)).max(axis=1) / np.maximum(np.diff(traj["t"]), 1e-9)
    assert steps.max() < 10.0  # rad/s: below every joint's speed limit, so no jump at a join
    # it starts and ends standing at rest
    for k in (0, -1):
        assert np.max(np.abs([traj[f"dq_{n}"][k] for n in plan["robot"]["joint_names"]])) < 1e-8


def test_kick_reaches_the_ball_at_speed(kick_plan_dir):
    """From the written trajectory alone (numeric forward kinematics of the csv): the kicking toe's
    edge midpoint is at the ball's x with the stated speed at t4, at rest along x at t5, and the
    kick passes the verifier."""
    from unigait import io
    from unigait.model.spatial import quat_to_matrix
    from unigait.robot import load_robot
    from unigait.robot.tree import forward_kinematics

    plan = io.read_plan(kick_plan_dir)
    assert plan["verification"]["pass"] is True
    assert plan["ball"]["foot_point"] == "left toe edge midpoint"
    robot = load_robot(kick_plan_dir / "robot.toml")
    names = plan["robot"]["joint_names"]
    traj = io.read_trajectory(kick_plan_dir / "trajectory.csv", names)
    leg = robot.legs["left"]
    toe_link = leg.sole.to_link(np.array([[leg.sole.length / 2, 0.0, 0.0]]))[0]
    foot = robot.tree.index(leg.foot_link)

    def toe(k: int) -> np.ndarray:
        q = np.array([traj[f"q_{n}"][k] for n in names])
        R, p = forward_kinematics(robot.tree, q)[foot]
        Rb = np.array(quat_to_matrix([traj[f"base_q{c}"][k] for c in "xyzw"]))
        pb = np.array([traj[f"base_{c}"][k] for c in "xyz"])
        return pb + Rb @ (p + R @ toe_link)

    p = plan["gait"]["parameters"]
    for event, x, vx in (("t4_ball", p["ball_x"], p["kick_speed"]), ("t5_x_max", p["ball_x"] + p["follow_through"], 0.0)):
        k = int(np.argmin(np.abs(traj["t"] - plan["events"][event])))
        dt = traj["t"][k + 1] - traj["t"][k - 1]
        assert toe(k)[0] == pytest.approx(x, abs=1e-4)
        assert (toe(k + 1)[0] - toe(k - 1)[0]) / dt == pytest.approx(vx, abs=0.02)  # central difference


def test_step_over_an_obstacle(obstacle_plan_dir, tmp_path):
    """The static step over a 3 cm box in the swing foot's lane passes the verifier, and the same
    motion fails it when the box is made taller than the sole's clearance."""
    import json
    import shutil

    from unigait.verify import verify_plan

    out = tmp_path / "over"
    shutil.copytree(obstacle_plan_dir, out)  # the box is changed below: on a copy
    plan = json.loads((out / "plan.json").read_text())
    box = plan["obstacle"]
    assert (box["x0"], box["x1"], box["height"]) == pytest.approx((-0.02, 0.02, 0.03)) and box["lane"] == "right"
    check = next(c for c in plan["verification"]["checks"] if c["name"] == "obstacle clearance")
    assert check["pass"] and check["worst"] < 0  # the sole clears the box top
    plan["obstacle"]["height"] = 0.03 - check["worst"] + 0.005  # 5 mm above the lowest pass
    (out / "plan.json").write_text(json.dumps(plan))
    tall = next(c for c in verify_plan(out)["checks"] if c["name"] == "obstacle clearance")
    assert not tall["pass"] and tall["worst"] == pytest.approx(0.005, abs=1e-6)


def test_obstacle_under_a_foothold_is_refused(capsys, tmp_path):
    assert main(["plan", "cyclic", "--preset", "static", "--obstacle=0.1,0.03,0.04", "--out", str(tmp_path / "x")]) == 2
    assert "under the right foothold" in capsys.readouterr().err


def test_sequence_guess_blends_into_the_cyclic_step(kid13):
    """A start gait that joins the cyclic step at its end is guessed, over its last step's double
    support, as the mirrored cyclic step (the step before it in a walk), and a stop gait over its
    first instants as the cyclic step; before the blend both are the IK guess unchanged."""
    from unigait.problem.cyclic import CyclicProblem
    from unigait.problem.sequence import JointState, SequenceProblem, standing_posture
    from unigait.solution import Solution
    from unigait.walk import state_at

    p = make_params("paper-walk", model=WalkParams)
    cyc = CyclicProblem(kid13, p)
    csol = Solution(cyc.tr, cyc.initial_guess())  # any cyclic motion will do for the guess
    rest = JointState.at_rest(standing_posture(kid13, cyc.fns, p))
    heights = {1: p.step_height, 2: p.step_height}
    T = p.period

    def guesses(schedule, first, last, end):
        kw = dict(heights=heights, nodefns=cyc.fns)
        plain = SequenceProblem(kid13, p, schedule, first, last, **kw)
        joined = SequenceProblem(kid13, p, schedule, first, last, joins=(csol, end), **kw)
        return plain, Solution(plain.tr, plain.initial_guess()), Solution(joined.tr, joined.initial_guess())

    pb, plain, joined = guesses(start_schedule(kid13, p), rest, state_at(csol, 0.0), "end")
    t1, a = pb.schedule.t1, pb.schedule.t1 - T
    late = np.linspace(t1 - p.double_support * T, t1, 7)
    want = kid13.mirror_q(csol.joints(late - a))
    err_joined, err_plain = (np.abs(g.joints(late) - want).max() for g in (joined, plain))
    assert err_joined < 1e-4 < err_plain  # measured: 5e-6 (the spline fit) and 0.012
    early = np.linspace(0.0, a - 0.05, 7)
    np.testing.assert_allclose(joined.joints(early), plain.joints(early), atol=0.02)

    pb, plain, joined = guesses(stop_schedule(kid13, p, stance="left", x=0.0), state_at(csol, 0.0), rest, "start")
    first = np.linspace(0.0, 0.05, 6)
    assert np.abs(joined.joints(first) - csol.joints(first)).max() < 0.02
    with pytest.raises(ValueError, match="joins"):
        SequenceProblem(kid13, p, pb.schedule, state_at(csol, 0.0), rest, heights=heights, nodefns=cyc.fns,
                        joins=(csol, "middle"))


def test_mirrored_base_orientation_is_the_reflected_rotation(kid13):
    """mirror_samples' closed form (-x, y, -z, w), w >= 0, is the quaternion of M R M
    (M = diag(1, -1, 1)) through the matrices, for random orientations."""
    from unigait.model.spatial import matrix_to_quat, quat_to_matrix
    from unigait.robot import MIRROR
    from unigait.walk import mirror_samples

    rng = np.random.default_rng(4)
    quat = rng.normal(size=(50, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    n = len(quat)
    zeros = lambda k: np.zeros((n, k))  # noqa: E731
    robot = kid13
    nj = len(robot.joint_names)
    S = Samples(np.arange(n) * 1e-3, ["p"] * n, zeros(nj), zeros(nj), zeros(nj), zeros(nj), zeros(3), quat,
                zeros(2), zeros(3), {"left": zeros(6), "right": zeros(6)})
    want = np.array([matrix_to_quat(MIRROR @ np.array(quat_to_matrix(q)) @ MIRROR) for q in quat])
    np.testing.assert_allclose(mirror_samples(robot, S).base_quat, want, atol=1e-12)


def test_a_walk_planned_in_one_process_is_the_same(walk_plan_dir, kid13):
    """Where it can, a walk builds its start gait in a second process while the cyclic step is
    solved, and solves it there (``unigait.parallel.start_job``); planned in one process instead,
    every piece takes the same iterations to the same cost and splines."""
    import json

    from unigait.walk import walk_pieces

    meta = json.loads((walk_plan_dir / "plan.json").read_text())
    written = {pc["name"]: pc for pc in json.loads((walk_plan_dir / "solution.json").read_text())["pieces"]}
    pieces = walk_pieces(kid13, WalkParams(**meta["gait"]["parameters"]), verbose=False, parallel=False)
    solved = {pc.name: pc for pc in pieces if pc.result is not None}
    assert set(solved) == set(meta["solver"]["pieces"]) == {"start", "c1", "stop"}
    for name, rec in meta["solver"]["pieces"].items():
        res = solved[name].result
        assert res.iterations == rec["iterations"], name
        assert res.objective == pytest.approx(rec["objective"], rel=1e-9), name
        ours, theirs = solved[name].solution.to_dict()["joints"], written[name]["joints"]
        np.testing.assert_allclose(np.array(ours["coeffs"]), np.array(theirs["coeffs"]), rtol=0, atol=1e-9)
