"""The static cyclic step solved, written, and passing the independent verifier (in CI)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from unigait import io
from unigait.cli import main


def test_plan_directory_contract(static_plan_dir):
    files = {p.name for p in static_plan_dir.iterdir()}
    # the plan's files, and the report `unigait plan` writes by default
    assert files == {"plan.json", "trajectory.csv", "solution.json", "robot.urdf", "robot.toml", "report.html"}
    plan = io.read_plan(static_plan_dir)
    assert plan["solver"]["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert plan["verification"]["pass"] is True
    names = plan["robot"]["joint_names"]
    traj = io.read_trajectory(static_plan_dir / "trajectory.csv", names)
    t = traj["t"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(plan["events"]["end"])
    assert np.all(np.diff(t) > 0) and np.max(np.diff(t)) <= 1e-3 + 1e-9
    for ev in plan["events"].values():
        assert np.min(np.abs(t - ev)) < 1e-9  # a row at every event
    # the stance foot carries everything in single support, the swing foot nothing
    ssp = np.array([p.startswith("ssp") for p in traj["phase"]])
    assert np.allclose(traj["right_fz"][ssp], 0) and np.all(traj["left_fz"][ssp] > 0)
    # solution.json re-evaluates the trajectory exactly
    from unigait.spline import QuarticSpline

    sol = json.loads((static_plan_dir / "solution.json").read_text())
    spline, C = QuarticSpline.from_dict(sol["joints"])
    q = spline.evaluate(C, t)
    assert np.allclose(q[:, 0], traj[f"q_{names[0]}"], atol=1e-8)


def test_verify_cli_passes(static_plan_dir, capsys):
    assert main(["verify", str(static_plan_dir)]) == 0
    assert "zmp in support polygon" in capsys.readouterr().out


def test_failed_solve_writes_nothing(tmp_path, capsys):
    out = tmp_path / "never"
    code = main(["plan", "cyclic", "--preset", "static", "--set", "sections=2",
                 "--max-iter", "3", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and not out.exists()
    assert "did not converge: Maximum_Iterations_Exceeded" in err and "t =" in err
    assert not list(tmp_path.iterdir())  # no partial directory left behind


def test_fast_step_keeps_the_zmp_in_the_stance_foot_up_to_the_landing(tmp_path):
    """At 0.52 m/s the dynamic step's ZMP reaches the stance foot's edge as the swing heel lands.
    Without a ZMP row at the end of single support seen from inside it (the heel strike's own
    node checks the grown, two-foot polygon), the plan left the stance foot by 8.4 mm between
    the last node and the landing, and the verifier refused it."""
    out = tmp_path / "fast"
    code = main(["plan", "cyclic", "--preset", "dynamic", "--set", "speed=0.52", "--quiet", "--no-report",
                 "--out", str(out)])
    assert code == 0
    meta = json.loads((out / "plan.json").read_text())
    assert meta["verification"]["pass"]


def test_a_refused_plan_names_more_nodes_as_a_remedy():
    """The verifier checks every millisecond, the solver at its nodes: the refusal names the
    `nodes` parameter one up, while there is one (the static step at 0.1 m/s broke the swing
    sole's bound by 2.6 mm between nodes with 3 per section and passed with 4)."""
    from unigait.plan import NODES_MAX, VerificationError

    report = {"checks": [{"name": "swing sole above ground", "pass": False, "worst": 0.00257, "unit": "m",
                          "t": 0.912, "tolerance": 0.001}]}
    text = str(VerificationError(report, nodes=3))
    assert "swing sole above ground" in text and "--set nodes=4 (this plan: 3 per section, at most 8)" in text
    assert "--set nodes" not in str(VerificationError(report, nodes=NODES_MAX))
    assert "--set nodes" not in str(VerificationError(report))
