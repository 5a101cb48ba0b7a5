"""Constraint terms one by one, on hand-made poses and wrenches whose answers are known."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from unigait.gait.params import make_params
from unigait.gait.reach import check_cyclic_reach
from unigait.gait.schedule import Contact, Foothold, cyclic_schedule
from unigait.errors import ParameterError
from unigait.problem import terms
from unigait.problem.guess import pitched_about_edge
from unigait.problem.cyclic import CyclicProblem
from unigait.problem.nlp import Rows


def out_with_sole(side, R, p, **extra):
    return {f"sole_R_{side}": ca.DM(R).reshape((9, 1)), f"sole_p_{side}": ca.DM(p), **extra}


def num(x):
    return np.array(ca.DM(x)).ravel()


def test_flat_contact_residual_is_the_pose_error(kid13):
    hold = Foothold("right", 0.2, -0.065, 0.1)
    out = out_with_sole("right", hold.rotation(), [0.2, -0.065, 0.0])
    assert np.allclose(num(terms.contact_residual(kid13, out, "right", Contact.FLAT, hold)), 0, atol=1e-15)
    out = out_with_sole("right", hold.rotation(), [0.203, -0.065, 0.001])
    r = num(terms.contact_residual(kid13, out, "right", Contact.FLAT, hold))
    np.testing.assert_allclose(r[:3], [0.003, 0.0, 0.001], atol=1e-15)


@pytest.mark.parametrize("contact,pitch", [(Contact.HEEL, -0.2), (Contact.TOE, 0.3)])
def test_edge_contact_allows_pitch_about_the_edge_only(kid13, contact, pitch):
    hold = Foothold("left", 0.0, 0.065, 0.0)
    half = kid13.legs["left"].sole.length / 2
    edge = np.array([-half if contact is Contact.HEEL else half, 0, 0])
    R, p = pitched_about_edge(hold, edge, pitch)
    r = num(terms.contact_residual(kid13, out_with_sole("left", R, p), "left", contact, hold))
    assert r.shape == (5,) and np.allclose(r, 0, atol=1e-15)
    # pitched about the centre instead: the edge leaves its line on the ground
    Rc = hold.rotation() @ np.array([[np.cos(pitch), 0, np.sin(pitch)], [0, 1, 0], [-np.sin(pitch), 0, np.cos(pitch)]])
    r = num(terms.contact_residual(kid13, out_with_sole("left", Rc, [0, 0.065, 0]), "left", contact, hold))
    assert np.abs(r[2]) == pytest.approx(half * abs(np.sin(pitch)), rel=1e-12)


def test_rolling_velocity_vanishes_for_rotation_about_the_edge(kid13):
    R = np.eye(3)
    half = kid13.legs["left"].sole.length / 2
    w = np.array([0.0, 2.0, 0.0])  # about the edge direction (y)
    v_centre = np.cross(w, np.array([half, 0, 0]))  # centre moves as the heel edge stays still
    tw = ca.DM(np.concatenate([v_centre, w]))
    assert np.allclose(num(terms.rolling_velocity(kid13, tw, ca.DM(R), "left", Contact.HEEL)), 0, atol=1e-15)
    tw = ca.DM([0.1, 0, 0, 0, 0, 0.5])  # sliding and yawing
    r = num(terms.rolling_velocity(kid13, tw, ca.DM(R), "left", Contact.HEEL))
    assert r[0] == pytest.approx(0.1 - 0.5 * 0.0) and r[-1] == pytest.approx(0.5)


def wrench_rows(kid13, w, contact=Contact.FLAT, margin=0.01, mu=0.5, R=np.eye(3)):
    rows = Rows()
    terms.add_wrench_rows(rows, kid13, ca.DM(w), ca.DM(R), "left", contact, Foothold("left", 0, 0), margin, mu)
    g, lb, ub = rows.stacked()
    return rows.names, num(g), lb, ub


def test_wrench_rows_centre_of_pressure_and_friction(kid13):
    sole = kid13.legs["left"].sole
    fz = 100.0
    names, g, lb, ub = wrench_rows(kid13, [0, 0, fz, 0, 0, 0])
    assert np.all(g <= ub) and np.all(g >= lb)
    # CoP 1 cm beyond the shrunk toe edge: x = length/2 - margin + 0.01 -> m_y = -x fz
    x = sole.length / 2 - 0.01 + 0.01
    names, g, lb, ub = wrench_rows(kid13, [0, 0, fz, 0, -x * fz, 0])
    cop = [gi for n, gi in zip(names, g) if n == "centre of pressure"]
    assert max(cop) == pytest.approx(0.01 * fz)
    # tangential force above mu fz
    names, g, lb, ub = wrench_rows(kid13, [60, 0, fz, 0, 0, 0])
    fr = [gi for n, gi in zip(names, g) if n == "friction"]
    assert max(fr) == pytest.approx(60 - 0.5 * fz)
    # pulling on the ground
    names, g, lb, ub = wrench_rows(kid13, [0, 0, -1, 0, 0, 0])
    assert g[names.index("normal force")] == -1 < lb[names.index("normal force")]


def test_edge_contact_wrench_has_no_moment_about_the_edge(kid13):
    half = kid13.legs["left"].sole.length / 2
    # a force at the toe edge midpoint, written about the sole centre: m = r x f
    f = np.array([0, 0, 50.0])
    m = np.cross([half, 0, 0], f)
    names, g, lb, ub = wrench_rows(kid13, np.concatenate([f, m]), Contact.TOE)
    assert abs(g[names.index("edge moment")]) < 1e-12
    names, g, lb, ub = wrench_rows(kid13, [0, 0, 50.0, 0, 0, 0], Contact.TOE)  # CoP at the centre, off the edge
    # about the edge midpoint that force has moment e x f with e = -(half, 0, 0): +half * 50 about y
    assert g[names.index("edge moment")] == pytest.approx(half * 50.0)


def test_zmp_polygon_rows_measure_distance(kid13):
    p = make_params("static", overrides={"zmp_margin": 0.0})
    ph = cyclic_schedule(kid13, p).phases[0]  # single support on the left foot at (0, foot_distance/2)
    A, b = ph.polygon.A, ph.polygon.b
    F = np.array([0, 0, 100.0])
    sole = kid13.legs["left"].sole
    # at the sole centre the nearest edge is a side (half the width) away; 1 cm past the toe: +1 cm
    for zx, expect in [(0.0, -sole.width / 2), (sole.length / 2 + 0.01, 0.01)]:
        zy = p.foot_distance / 2
        M = np.array([zy * F[2], -zx * F[2], 0])  # zmp (x, y) = (-M_y/F_z, M_x/F_z)
        g = A @ np.array([-M[1], M[0]]) - b * F[2]
        assert g.max() / F[2] == pytest.approx(expect, abs=1e-12)


def test_lateral_pairs_follow_the_axes(kid13):
    pairs = terms.lateral_pairs(kid13)
    hr = kid13.index("left", "hip_roll")
    assert pairs == [(kid13.index("left", "ankle_roll"), hr, -1.0), (kid13.index("right", "hip_roll"), hr, 1.0),
                     (kid13.index("right", "ankle_roll"), hr, -1.0)]


def test_geometry_of_kid13(kid13):
    assert terms.standing_base_height(kid13) == pytest.approx(0.43)
    assert terms.ankle_height(kid13, "left") == pytest.approx(0.05)


def test_reach_checks_name_the_parameter(kid13):
    with pytest.raises(ParameterError, match=r"step_length = 0.3 m is beyond the legs' reach"):
        check_cyclic_reach(kid13, 0.3, 0.04, 0.025)
    with pytest.raises(ParameterError, match=r"step_height = 0.14 m is more than the knee allows"):
        check_cyclic_reach(kid13, 0.15, 0.14, 0.1)
    check_cyclic_reach(kid13, 0.2, 0.04, 0.025)


def test_problem_is_inspectable_before_solving(kid13):
    pb = CyclicProblem(kid13, make_params("static", overrides={"sections": 2}))
    text = pb.nlp.describe()
    for name in ("periodicity (mirror)", "zmp in support polygon", "contact heel", "contact toe",
                 "lateral coordination", "torque limit", "swing sole above ground", "apex height"):
        assert name in text
    x0 = pb.initial_guess()
    assert x0.shape == (pb.nlp.x.shape[0],) and np.all(np.isfinite(x0))


def test_clearance_grid_covers_the_middle_of_the_swing(kid13):
    """The swing clearance is bounded on a grid that starts and ends with the window the verifier
    checks (CLEARANCE_WINDOW), no coarser than CLEARANCE_GRID points per spline section, and its
    rows are the swing sole's corner heights (kinematics of q alone): at the initial guess they
    agree with the nodes' sole poses."""
    from unigait.constants import CLEARANCE_WINDOW
    from unigait.solution import Solution

    p = make_params("dynamic")
    pb = CyclicProblem(kid13, p)
    nlp, tr = pb.nlp, pb.tr
    rows = np.array([n == "swing clearance" for n in nlp.names])
    t = np.concatenate([b.t for b in nlp.blocks])[rows]
    assert np.all(nlp.lbg[rows] == p.swing_clearance) and np.all(np.isinf(nlp.ubg[rows]))
    ((t0, t1),) = set(terms.swing_windows(pb.schedule).values())
    lo, hi = (t0 + f * (t1 - t0) for f in CLEARANCE_WINDOW)
    ts = np.unique(t)
    assert ts[0] == pytest.approx(lo) and ts[-1] == pytest.approx(hi)
    assert np.diff(ts).max() <= np.diff(tr.knots).max() / terms.CLEARANCE_GRID + 1e-12
    # the rows' values at the guess are the swing sole's corner heights from the node function's
    # sole pose (an independent path: sole_p + sole_R @ corner)
    from unigait.problem.nodes import NODE_OUT

    x0 = pb.initial_guess()
    g = np.array(ca.Function("g", [nlp.x], [nlp.g])(x0)).ravel()[rows]
    S, side = Solution(tr, x0), pb.schedule.swing
    for k in (0, len(ts) // 2, len(ts) - 1):
        ph = pb.schedule.phase_at(ts[k])
        hold = ph.footholds[ph.anchor]
        q, dq, ddq = (S.joints(np.array([ts[k]]), d)[0] for d in range(3))
        out = dict(zip(NODE_OUT, pb.fns.node(ph.anchor, side)(q, dq, ddq, np.zeros(6), [hold.x, hold.y, hold.yaw],
                                                              np.zeros(4))))
        R = np.array(out[f"sole_R_{side}"]).reshape(3, 3, order="F")
        z = (np.array(out[f"sole_p_{side}"]).ravel() + kid13.legs[side].sole.corners_local() @ R.T)[:, 2]
        np.testing.assert_allclose(g[4 * k:4 * k + 4], z, atol=1e-12)


def test_without_a_clearance_the_grid_bounds_the_whole_swing_at_zero(kid13):
    """With swing_clearance 0 (the kick) the grid bounds every swing-sole corner at 0 over the
    whole swing, between the nodes (whose own rows bound it there) and short of the contact
    instants at its ends, no coarser than CLEARANCE_GRID points per spline section: bounded at
    the nodes only, a warm-started kick sank 2 mm below the ground between them."""
    from unigait.gait.params import KickParams
    from unigait.problem.kick import KickProblem

    p = make_params("paper-kick", model=KickParams)
    assert p.swing_clearance == 0.0
    pb = KickProblem(kid13, p)
    nlp, tr = pb.nlp, pb.tr
    rows = np.array([n == "swing clearance" for n in nlp.names])
    assert rows.any() and np.all(nlp.lbg[rows] == 0.0) and np.all(np.isinf(nlp.ubg[rows]))
    ts = np.unique(np.concatenate([b.t for b in nlp.blocks])[rows])
    assert np.min(np.abs(ts[:, None] - tr.t_nodes[None, :])) > 1e-9  # no node's row repeated
    step = np.diff(tr.knots).max() / terms.CLEARANCE_GRID + 1e-12
    for t0, t1 in set(terms.swing_windows(pb.schedule).values()):
        inside = ts[(ts > t0) & (ts < t1)]
        assert inside.size and inside[0] - t0 <= step and t1 - inside[-1] <= step
        # with the nodes, where the grid leaves a point out, no gap is wider than the grid's step
        both = np.union1d(inside, tr.t_nodes[(tr.t_nodes > t0) & (tr.t_nodes < t1)])
        assert np.diff(both).max() <= step


def test_zmp_is_bounded_at_a_landing_in_the_polygon_before_it(kid13):
    """At the heel strike's node, the ZMP rows of the grown polygon and those of the stance foot's
    alone (single support's end, seen from inside it: the total ground wrench is continuous
    there); at mid-swing and where the heel rolls flat, only the phase's own."""
    pb = CyclicProblem(kid13, make_params("dynamic"))
    nlp, phases = pb.nlp, pb.schedule.phases
    name = np.concatenate([b.name for b in nlp.blocks])
    t = np.concatenate([b.t for b in nlp.blocks]) * nlp.time_scale
    phase = np.concatenate([b.phase for b in nlp.blocks])
    zmp = name == "zmp in support polygon"

    def rows_at_start(i):
        return int(np.sum(zmp & (phase == phases[i].name) & np.isclose(t, phases[i].t0, atol=1e-12)))

    assert [ph.name for ph in phases[:4]] == ["ssp_rise", "ssp_fall", "ds_heel", "ds_flat"]
    sizes = [len(ph.polygon.b) for ph in phases]
    assert rows_at_start(2) == sizes[2] + sizes[1] == 9
    assert rows_at_start(1) == sizes[1] and rows_at_start(3) == sizes[3]
    assert not phases[1].polygon.contains(phases[2].polygon) and phases[2].polygon.contains(phases[1].polygon)
