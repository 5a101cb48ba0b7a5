"""Gait parameters, presets, overrides and the cyclic schedule (no solving)."""

from __future__ import annotations

import numpy as np
import pytest

from unigait.cli import main
from unigait.errors import ParameterError
from unigait.gait.params import PRESETS, make_params
from unigait.gait.schedule import Contact, cyclic_schedule, support_polygon


def test_presets_match_the_paper():
    assert make_params("static").speed == pytest.approx(0.15)
    assert make_params("dynamic").speed == pytest.approx(0.4)
    assert set(PRESETS) == {"static", "dynamic", "paper-walk", "paper-kick"}
    from unigait.gait.params import WalkParams

    w = make_params("paper-walk", model=WalkParams)  # paper Sect. 6.1
    assert (w.speed, w.start_step, w.stop_step, 2 * w.step_length, w.step_height, w.double_support) == \
        pytest.approx((0.15, 0.15, 0.15, 0.3, 0.04, 0.3))
    from unigait.gait.params import KickParams

    k = make_params("paper-kick", model=KickParams)  # paper Sect. 6.2
    assert (k.ball_x, k.ball_y, k.kick_speed) == pytest.approx((0.02, 0.065, 2.0))


def test_kick_defaults_are_the_planned_kick():
    """KickParams() from Python is the kick the CLI plans (paper-kick, verified in CI): the
    walking defaults it would otherwise inherit plan a kick the verifier rejects."""
    from unigait.gait.params import KickParams

    assert KickParams().model_dump() == make_params("paper-kick", model=KickParams).model_dump()
    assert make_params(None, model=KickParams).model_dump() == KickParams().model_dump()


def test_overrides_and_gait_file(tmp_path):
    f = tmp_path / "g.toml"
    f.write_text("speed = 0.3\nstep_height = 0.03\n")
    p = make_params("dynamic", gait_file=f, overrides={"step_height": 0.05})
    assert p.speed == 0.3 and p.step_height == 0.05 and p.step_length == PRESETS["dynamic"]["step_length"]


@pytest.mark.parametrize("over,pattern", [
    ({"speed": -0.1}, r"speed: Input should be greater than 0"),
    ({"step_length": 0.9}, r"step_length: Input should be less than or equal to 0.4"),
    ({"step_height": 0.5}, r"step_height: Input should be less than or equal to 0.15"),
    ({"ds_heel": 0.6, "ds_flat": 0.5}, r"toe roll"),
    ({"speed": 0.01}, r"s per step; allowed 0.2 to 4 s"),
    ({"speeed": 0.2}, r"unknown gait parameter\(s\) speeed"),
])
def test_bad_parameters_name_the_field(over, pattern):
    with pytest.raises(ParameterError, match=pattern):
        make_params("dynamic", overrides=over)


def test_cli_bad_parameter_exits_2(capsys, tmp_path):
    assert main(["plan", "cyclic", "--set", "speed=-1", "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err
    assert "speed" in err and "greater than 0" in err and "Traceback" not in err
    assert not (tmp_path / "p").exists()


def test_cyclic_schedule(kid13):
    p = make_params("static")
    s = cyclic_schedule(kid13, p)
    ev = s.events
    assert list(ev) == ["toe_off", "swing_apex", "heel_strike", "front_flat", "rear_heel_off", "end"]
    assert np.all(np.diff(list(ev.values())) > 0)
    assert ev["end"] == pytest.approx(p.step_length / p.speed)
    assert ev["heel_strike"] == pytest.approx((1 - p.double_support) * ev["end"])
    names = [ph.name for ph in s.phases]
    assert names == ["ssp_rise", "ssp_fall", "ds_heel", "ds_flat", "ds_toe"]
    c = {ph.name: ph.contact for ph in s.phases}
    assert c["ssp_rise"] == {"left": Contact.FLAT, "right": Contact.NONE}
    assert c["ds_heel"]["right"] is Contact.HEEL and c["ds_toe"]["left"] is Contact.TOE
    assert [ph.anchor for ph in s.phases] == ["left"] * 4 + ["right"]


def test_support_polygons_are_shrunk_hulls(kid13):
    p = make_params("static", overrides={"zmp_margin": 0.01})
    s = cyclic_schedule(kid13, p)
    sole = kid13.legs["left"].sole
    ssp = s.phases[0].polygon
    # single support: the stance sole shrunk by 1 cm on each side
    assert ssp.margin(np.array([0.0, p.foot_distance / 2])) == pytest.approx(sole.width / 2 - 0.01)
    assert ssp.margin(np.array([sole.length / 2, p.foot_distance / 2])) == pytest.approx(-0.01)
    # double support with both feet flat: the hull contains the midpoint between the feet
    flat = s.phases[3].polygon
    assert flat.margin(np.array([p.step_length / 2, 0.0])) > 0
    # heel roll: the front foot contributes only its heel edge
    heel = s.phases[2].polygon
    assert heel.margin(np.array([p.step_length + 0.03, -p.foot_distance / 2])) < 0
    square = support_polygon(np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]]), 0.1)
    np.testing.assert_allclose(sorted(square.vertices.tolist()), [[0.1, 0.1], [0.1, 0.9], [0.9, 0.1], [0.9, 0.9]])


def test_a_margin_wider_than_the_polygon_is_refused():
    """A margin that turns the shrunk polygon inside out (here wider than half the square) is
    refused, not written as ZMP rows that no point satisfies."""
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
    assert support_polygon(square, 0.49).margin(np.array([0.5, 0.5])) == pytest.approx(0.01)
    with pytest.raises(ParameterError, match="leaves no support polygon"):
        support_polygon(square, 0.51)
