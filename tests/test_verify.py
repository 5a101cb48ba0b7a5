"""The independent verifier (unigait.verify).

Two kinds of plan are checked:
* a synthetic plan built here with Pinocchio (kid13 squatting in double support, base twist and
  acceleration by finite differences of its pose, wrenches split by least squares), so every test
  of the checks and of bad input runs without a solver;
* a solved plan (``plan_dir``): the directory named by UNIGAIT_TEST_PLAN, else a conftest fixture
  ``static_plan_dir``, else those tests are skipped.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from unigait import io
from unigait.constants import GRAVITY
from unigait.io import PlanFileError
from unigait.robot import load_robot
from unigait.verify import format_report, verify_plan

SIDES = ("left", "right")


# ----------------------------------------------------------------------------- synthetic plan
def _squat_plan(directory: Path, duration: float = 0.2) -> Path:
    """kid13 bobbing up and down on two flat feet (hip -th, knee 2 th, ankle -th on both legs)."""
    robot = load_robot("kid13")
    directory.mkdir(parents=True)
    io.copy_robot(robot, directory)
    model = pin.buildModelFromUrdf(str(directory / "robot.urdf"), pin.JointModelFreeFlyer())
    model.gravity = pin.Motion(np.array([0, 0, -GRAVITY]), np.zeros(3))
    names = list(robot.joint_names)
    perm = np.array([names.index(model.names[i]) for i in range(2, model.njoints)])
    fid = {}
    for s in SIDES:
        f = model.frames[model.getFrameId(robot.legs[s].foot_link)]
        sole = robot.legs[s].sole
        fid[s] = model.addFrame(pin.Frame(f"{s}_sole_t", f.parentJoint, f.placement * pin.SE3(sole.R, sole.center),
                                          pin.FrameType.OP_FRAME))
    data = model.createData()
    w = 2 * np.pi  # a slow bob: 1 s period

    def joints(t, d):  # d-th derivative of the joint vector (plan order)
        th = [0.4 + 0.05 * np.sin(w * t), 0.05 * w * np.cos(w * t), -0.05 * w * w * np.sin(w * t)][d]
        q = np.zeros(len(names))
        for s in SIDES:
            for role, k in (("hip_pitch", -1.0), ("knee", 2.0), ("ankle_pitch", -1.0)):
                q[robot.index(s, role)] = k * th
        return q

    def sole_rel(t):  # sole placements with the base at the origin
        q = np.concatenate([[0, 0, 0, 0, 0, 0, 1], joints(t, 0)[perm]])
        pin.framesForwardKinematics(model, data, q)
        return {s: data.oMf[fid[s]].copy() for s in SIDES}

    rel0 = sole_rel(0.0)
    hold_l = pin.SE3(np.eye(3), np.array([0.0, rel0["left"].translation[1], 0.0]))
    base = lambda t: hold_l * sole_rel(t)["left"].inverse()  # noqa: E731  (left sole fixed)
    h = 1e-4
    twist = lambda t: pin.log6(base(t - h).inverse() * base(t + h)).vector / (2 * h)  # noqa: E731

    t = io.sample_times(0.0, duration, {"start": 0.0, "end": duration})
    N, n = len(t), len(names)
    S = SimpleNamespace(t=t, phase=["ds_flat"] * N, base_p=np.zeros((N, 3)), base_quat=np.zeros((N, 4)),
                        q=np.zeros((N, n)), dq=np.zeros((N, n)), ddq=np.zeros((N, n)), tau=np.zeros((N, n)),
                        zmp=np.zeros((N, 2)), com=np.zeros((N, 3)), wrench={s: np.zeros((N, 6)) for s in SIDES})
    for k, tk in enumerate(t):
        M = base(tk)
        xyzq = pin.SE3ToXYZQUAT(M)
        q = np.concatenate([xyzq, joints(tk, 0)[perm]])
        v = np.concatenate([twist(tk), joints(tk, 1)[perm]])
        a = np.concatenate([(twist(tk + h) - twist(tk - h)) / (2 * h), joints(tk, 2)[perm]])
        tau_full = pin.rnea(model, data, q, v, a)
        J = {s: pin.computeFrameJacobian(model, data, q, fid[s], pin.LOCAL_WORLD_ALIGNED) for s in SIDES}
        G = np.hstack([J[s][:, :6].T for s in SIDES])
        wr = np.linalg.lstsq(G, tau_full[:6], rcond=None)[0]
        tau = tau_full[6:] - J["left"][:, 6:].T @ wr[:6] - J["right"][:, 6:].T @ wr[6:]
        F = M.rotation @ tau_full[:3]
        Mo = M.rotation @ tau_full[3:6] + np.cross(M.translation, F)
        S.base_p[k], S.base_quat[k] = xyzq[:3], xyzq[3:]
        inv = np.argsort(perm)
        S.q[k], S.dq[k], S.ddq[k], S.tau[k] = q[7:][inv], v[6:][inv], a[6:][inv], tau[inv]
        S.zmp[k], S.com[k] = [-Mo[1] / F[2], Mo[0] / F[2]], pin.centerOfMass(model, data, q)
        S.wrench["left"][k], S.wrench["right"][k] = wr[:6], wr[6:]
    io.write_trajectory(directory / "trajectory.csv", names, S)

    hold = {s: (base(0.0) * sole_rel(0.0)[s]).translation for s in SIDES}
    a_, b_, m = robot.legs["left"].sole.length / 2, robot.legs["left"].sole.width / 2, 0.01
    xs, ys = [hold["left"][0] - a_ + m, hold["left"][0] + a_ - m], [hold["right"][1] - b_ + m, hold["left"][1] + b_ - m]
    poly = {"vertices": [[xs[0], ys[0]], [xs[1], ys[0]], [xs[1], ys[1]], [xs[0], ys[1]]],
            "A": [[1, 0], [-1, 0], [0, 1], [0, -1]], "b": [xs[1], -xs[0], ys[1], -ys[0]]}
    plan = {"format": io.FORMAT, "format_version": io.FORMAT_VERSION,
            "robot": {**io.robot_section(robot), "urdf": "robot.urdf", "spec": "robot.toml"},
            "gait": {"kind": "squat", "parameters": {"friction": 0.6, "zmp_margin": m, "squat": 0.005}},
            "events": {"start": 0.0, "end": duration},
            "phases": [{"name": "ds_flat", "t0": 0.0, "t1": duration, "contact": {"left": "flat", "right": "flat"},
                        "anchor": "left", "support_polygon": poly}],
            "footholds": [{"side": s, "x": float(hold[s][0]), "y": float(hold[s][1]), "yaw": 0.0} for s in SIDES]}
    io.write_json(directory / "plan.json", plan)
    return directory


@pytest.fixture(scope="module")
def _synthetic(tmp_path_factory):
    return _squat_plan(tmp_path_factory.mktemp("synthetic") / "plan")


@pytest.fixture
def synthetic(_synthetic, tmp_path):
    """A fresh copy for each test (tests tamper with it)."""
    return Path(shutil.copytree(_synthetic, tmp_path / "plan"))


@pytest.fixture
def plan_dir(request, tmp_path):
    src = os.environ.get("UNIGAIT_TEST_PLAN")
    if not src:
        try:
            src = request.getfixturevalue("static_plan_dir")
        except pytest.FixtureLookupError:
            pytest.skip("no solved plan: set UNIGAIT_TEST_PLAN=/path/to/plan or provide a static_plan_dir fixture")
    return Path(shutil.copytree(src, tmp_path / "solved"))


def _check(report, name):
    return next(c for c in report["checks"] if c["name"] == name)


def _edit_csv(directory: Path, fn) -> None:
    path = directory / "trajectory.csv"
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    head, body = rows[0], rows[1:]
    fn(head, body)
    with open(path, "w", newline="") as fh:
        csv.writer(fh).writerows([head] + body)


def _shift(column: str, delta: float, rows=None):
    def fn(head, body):
        j = head.index(column)
        for i in range(len(body)) if rows is None else rows:
            body[i][j] = repr(float(body[i][j]) + delta)
    return fn


# ----------------------------------------------------------------------------- synthetic plan
def test_synthetic_plan_passes(synthetic):
    report = verify_plan(synthetic)
    assert report["pass"], format_report(report)
    assert report["rows"] == 201
    names = [c["name"] for c in report["checks"]]
    for n in ("anchor sole at foothold", "dynamics residual (base)", "dynamics residual (joints)",
              "zmp agrees with dynamics", "com agrees with kinematics", "contact flat", "joint angle limit",
              "joint velocity limit", "torque limit", "normal force", "friction", "centre of pressure",
              "zmp in support polygon", "squat"):
        assert n in names
    assert not any(n.startswith("periodicity") or n == "swing sole above ground" for n in names)
    # finite-difference base motion vs the verifier's anchor-derived one: residual at rounding level
    assert report["dynamics_residual"]["joints_max"] < 1e-5
    assert report["dynamics_residual"]["base_max"] < 1e-5
    assert _check(report, "zmp in support polygon")["worst"] < -0.02  # well inside
    assert report["elapsed_s"] < 3.0
    json.dumps(report)  # plan.json stores it


def test_format_report_lists_every_check(synthetic):
    report = verify_plan(synthetic)
    text = format_report(report)
    for c in report["checks"]:
        assert c["name"] in text
    assert "PASSED" in text


def test_torque_offset_fails_the_dynamics_residual(synthetic):
    _edit_csv(synthetic, _shift("tau_l_knee", 1.0))
    report = verify_plan(synthetic)
    c = _check(report, "dynamics residual (joints)")
    assert not report["pass"] and not c["pass"]
    assert c["worst"] == pytest.approx(1.0, abs=1e-4) and c["rows_violated"] == report["rows"]
    assert _check(report, "dynamics residual (base)")["pass"]


def test_wrench_offset_fails_the_base_residual(synthetic):
    _edit_csv(synthetic, _shift("right_fz", 2.0, rows=[50]))
    report = verify_plan(synthetic)
    c = _check(report, "dynamics residual (base)")
    assert not c["pass"] and c["t"] == pytest.approx(0.05) and c["rows_violated"] == 1


def test_zmp_outside_the_support_polygon_fails(synthetic):
    _edit_csv(synthetic, _shift("zmp_x", 0.5, rows=[100]))
    report = verify_plan(synthetic)
    c = _check(report, "zmp in support polygon")
    assert not c["pass"] and c["worst"] > 0.4 and c["t"] == pytest.approx(0.1)
    assert not _check(report, "zmp agrees with dynamics")["pass"]


def test_moved_base_breaks_the_anchor(synthetic):
    _edit_csv(synthetic, _shift("base_x", 0.01))
    report = verify_plan(synthetic)
    assert _check(report, "anchor sole at foothold")["worst"] == pytest.approx(0.01, abs=1e-6)
    assert not _check(report, "contact flat")["pass"]


def test_joint_over_its_limit_fails(synthetic):
    _edit_csv(synthetic, _shift("q_r_knee", 3.0, rows=[7]))
    report = verify_plan(synthetic)
    c = _check(report, "joint angle limit")
    assert not c["pass"] and c["t"] == pytest.approx(0.007)


def _set_contact(directory: Path, side: str, state: str) -> None:
    plan = json.loads((directory / "plan.json").read_text())
    plan["phases"][0]["contact"][side] = state
    (directory / "plan.json").write_text(json.dumps(plan))


def test_a_loaded_foot_declared_off_the_ground(synthetic):
    _set_contact(synthetic, "right", "none")
    report = verify_plan(synthetic)
    c = _check(report, "no wrench on a foot off the ground")
    assert not c["pass"] and c["worst"] > 10.0  # the right foot carries about half the weight
    assert abs(_check(report, "swing sole above ground")["worst"]) < 1e-6  # flat on the ground: zero margin
    assert "contact flat" not in [c["name"] for c in report["checks"]]  # only the anchor is in contact


def test_heel_contact_checks_the_heel_edge(synthetic):
    _set_contact(synthetic, "right", "heel")
    report = verify_plan(synthetic)
    assert _check(report, "contact heel")["worst"] < 1e-6  # the flat sole's heel edge is where it belongs
    assert abs(_check(report, "rolling sole above ground")["worst"]) < 1e-6  # its toe corners touch
    assert not _check(report, "centre of pressure")["pass"]  # but the force acts mid-sole, off the edge


# ----------------------------------------------------------------------------- bad input
def test_not_a_directory(tmp_path):
    with pytest.raises(PlanFileError, match="not a directory"):
        verify_plan(tmp_path / "nothing")


def test_missing_plan_json(synthetic):
    (synthetic / "plan.json").unlink()
    with pytest.raises(PlanFileError, match="plan.json"):
        verify_plan(synthetic)


def test_missing_trajectory(synthetic):
    (synthetic / "trajectory.csv").unlink()
    with pytest.raises(PlanFileError, match="trajectory.csv"):
        verify_plan(synthetic)


def test_missing_urdf(synthetic):
    (synthetic / "robot.urdf").unlink()
    with pytest.raises(PlanFileError, match="robot.urdf"):
        verify_plan(synthetic)


def test_truncated_mid_row(synthetic):
    path = synthetic / "trajectory.csv"
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    with pytest.raises(PlanFileError, match="trajectory.csv"):
        verify_plan(synthetic)


def test_truncated_at_a_row_boundary(synthetic):
    _edit_csv(synthetic, lambda head, body: body.__delitem__(slice(150, None)))
    with pytest.raises(PlanFileError, match="trajectory.csv.*truncated"):
        verify_plan(synthetic)


def test_value_not_finite(synthetic):
    _edit_csv(synthetic, lambda head, body: body[3].__setitem__(head.index("tau_l_knee"), "nan"))
    with pytest.raises(PlanFileError, match="trajectory.csv"):
        verify_plan(synthetic)


def test_a_quoted_trajectory_file_reads_alike(synthetic):
    """trajectory.csv as unigait writes it (no field quoted) is split at line ends and commas
    directly; with quoted fields it goes through csv.reader: the same columns and the same errors."""
    path = synthetic / "trajectory.csv"
    names = json.loads((synthetic / "plan.json").read_text())["robot"]["joint_names"]
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))

    def write(rows, quoting):
        with open(path, "w", newline="") as fh:
            csv.writer(fh, quoting=quoting).writerows(rows)

    plain = io.read_trajectory(path, names)
    write(rows, csv.QUOTE_ALL)
    quoted = io.read_trajectory(path, names)
    assert list(quoted) == list(plain) and quoted["phase"] == plain["phase"]
    assert all(np.array_equal(quoted[k], plain[k]) for k in plain if k != "phase")
    n = len(rows[0])
    for edit, message in ((lambda rr: rr[5].__setitem__(3, "x"), "column 'base_y' holds a value that is not a number"),
                          (lambda rr: rr[7].pop(), f"row 8 has {n - 1} of {n} columns"),
                          (lambda rr: rr.insert(4, []), f"row 5 has 0 of {n} columns")):
        for quoting in (csv.QUOTE_MINIMAL, csv.QUOTE_ALL):
            rr = [list(r) for r in rows]
            edit(rr)
            write(rr, quoting)
            with pytest.raises(PlanFileError, match=message):
                io.read_trajectory(path, names)


def test_verifier_does_not_import_the_optimiser():
    code = ("import sys, unigait.verify; bad = [m for m in sys.modules if m == 'casadi' or "
            "m.startswith(('unigait.model', 'unigait.problem', 'unigait.solution'))]; print(bad); sys.exit(bool(bad))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


# ----------------------------------------------------------------------------- solved plan
CONSISTENCY = ("anchor sole at foothold", "anchor sole tilt", "dynamics residual (base)",
               "dynamics residual (joints)", "zmp agrees with dynamics", "com agrees with kinematics")


def test_solved_plan_is_consistent(plan_dir):
    """What the optimiser's model must agree on with Pinocchio, whatever the constraints do."""
    report = verify_plan(plan_dir)
    for name in CONSISTENCY:
        assert _check(report, name)["pass"], format_report(report)
    assert report["elapsed_s"] < 3.0
    if json.loads((plan_dir / "plan.json").read_text())["gait"]["kind"] == "cyclic":
        per = [c for c in report["checks"] if c["name"].startswith("periodicity")]
        assert len(per) == 5 and all(c["pass"] for c in per), format_report(report)


def test_solved_plan_passes(plan_dir):
    report = verify_plan(plan_dir)
    assert report["pass"], format_report(report)


def test_solved_plan_broken_periodicity(plan_dir):
    plan = json.loads((plan_dir / "plan.json").read_text())
    if plan["gait"]["kind"] != "cyclic":
        pytest.skip("not a cyclic plan")
    _edit_csv(plan_dir, lambda head, body: _shift("q_l_knee", 0.01, rows=[len(body) - 1])(head, body))
    report = verify_plan(plan_dir)
    c = _check(report, "periodicity (joint angles)")
    assert not c["pass"] and c["worst"] == pytest.approx(0.01, abs=1e-6)


def test_solved_plan_keeps_its_swing_clearance(plan_dir):
    """The planned mid-swing clearance is checked at 1 kHz; claiming 1 cm more than the plan was
    made with fails by about that much."""
    report = verify_plan(plan_dir)
    plan = json.loads((plan_dir / "plan.json").read_text())
    h = plan["gait"]["parameters"]["swing_clearance"]
    name = f"swing clearance ({h * 1e3:g} mm, mid-swing)"
    c = _check(report, name)
    assert c["pass"] and c["worst"] < 1e-3, format_report(report)
    plan["gait"]["parameters"]["swing_clearance"] = h + 0.01
    (plan_dir / "plan.json").write_text(json.dumps(plan))
    c = _check(verify_plan(plan_dir), f"swing clearance ({(h + 0.01) * 1e3:g} mm, mid-swing)")
    assert not c["pass"] and 0.009 < c["worst"] < 0.011


def test_long_plans_are_verified_in_two_halves_alike(walk_plan_dir, monkeypatch):
    """The walk (over PARALLEL_ROWS samples) is checked in two halves side by side where the
    machine can: the same report, check for check, as one pass over every sample."""
    import unigait.verify as V
    from unigait.parallel import can_fork

    names = json.loads((walk_plan_dir / "plan.json").read_text())["robot"]["joint_names"]
    n = len(io.read_trajectory(walk_plan_dir / "trajectory.csv", names)["t"])
    assert n >= V.PARALLEL_ROWS
    split = verify_plan(walk_plan_dir)
    monkeypatch.setattr(V, "PARALLEL_ROWS", n + 1)
    whole = verify_plan(walk_plan_dir)
    assert split["checks"] == whole["checks"] and split["pass"]
    if not can_fork():
        pytest.skip("one core or no fork: both runs took the serial path")
