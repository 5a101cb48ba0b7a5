"""Robot loading, the derived mirror map, the summary, and bad input."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from unigait.cli import main
from unigait.errors import RobotSpecError
from unigait.robot import MIRROR, load_robot
from unigait.robot.bundled import bundled_spec
from unigait.robot.tree import forward_kinematics


def test_kid13_shape(kid13):
    assert kid13.n == 12
    assert len(kid13.tree.bodies) == 13
    assert 10.0 <= kid13.total_mass <= 15.0
    assert kid13.legs["left"].sole.length == pytest.approx(0.15, abs=0.02)
    assert np.all(kid13.velocity > 0) and np.all(kid13.effort > 0)
    # finite angle limits on every joint, with zero (standing straight) inside them
    assert np.all(np.isfinite(kid13.lower)) and np.all(np.isfinite(kid13.upper))
    assert np.all(kid13.lower <= 0) and np.all(kid13.upper > 0)


def test_mirror_twice_is_identity(kid13, rng):
    for _ in range(20):
        q = rng.normal(size=kid13.n)
        np.testing.assert_array_equal(kid13.mirror_q(kid13.mirror_q(q)), q)
    P = kid13.mirror_matrix()
    np.testing.assert_array_equal(P @ P, np.eye(kid13.n))


def test_mirror_signs_follow_roles(kid13):
    for role, expected in [("hip_yaw", -1), ("hip_roll", -1), ("hip_pitch", 1), ("knee", 1),
                           ("ankle_pitch", 1), ("ankle_roll", -1)]:
        i, j = kid13.index("left", role), kid13.index("right", role)
        assert kid13.mirror_index[i] == j and kid13.mirror_index[j] == i
        assert kid13.mirror_sign[i] == expected


def test_mirrored_posture_has_mirrored_feet(kid13, rng):
    tree = kid13.tree
    for _ in range(20):
        q = rng.uniform(-0.6, 0.6, kid13.n)
        a, b = forward_kinematics(tree, q), forward_kinematics(tree, kid13.mirror_q(q))
        for side, other in (("left", "right"), ("right", "left")):
            i = tree.index(kid13.legs[side].foot_link)
            j = tree.index(kid13.legs[other].foot_link)
            np.testing.assert_allclose(b[j][1], MIRROR @ a[i][1], atol=1e-12)
            np.testing.assert_allclose(b[j][0], MIRROR @ a[i][0] @ MIRROR, atol=1e-12)


def test_robot_show_prints_summary(capsys):
    assert main(["robot", "show"]) == 0
    out = capsys.readouterr().out
    for word in ("total mass", "leg length", "l_knee", "hip_yaw", "sole", "kg", "N m", "rad/s"):
        assert word in out


# ----------------------------------------------------------------- bad input
@pytest.fixture
def kid13_copy(tmp_path) -> Path:
    src = bundled_spec("kid13")
    shutil.copy(src, tmp_path / "kid13.toml")
    shutil.copy(src.parent / "kid13.urdf", tmp_path / "kid13.urdf")
    return tmp_path / "kid13.toml"


def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))


def expect_error(spec: Path, pattern: str, capsys) -> None:
    with pytest.raises(RobotSpecError, match=pattern):
        load_robot(spec)
    assert main(["robot", "show", str(spec)]) == 2
    err = capsys.readouterr().err
    assert re.search(pattern, err) and "Traceback" not in err


def test_missing_urdf(kid13_copy, capsys):
    (kid13_copy.parent / "kid13.urdf").unlink()
    expect_error(kid13_copy, "URDF file not found", capsys)


def test_missing_spec(tmp_path, capsys):
    expect_error(tmp_path / "nope.toml", "spec file not found", capsys)


def test_spec_names_unknown_joint(kid13_copy, capsys):
    edit(kid13_copy, 'knee = "l_knee"', 'knee = "l_kneee"')
    expect_error(kid13_copy, r"legs\.left\.knee names joint 'l_kneee', which kid13\.urdf lacks", capsys)


def test_leg_with_a_prismatic_joint(kid13_copy, capsys):
    edit(kid13_copy.parent / "kid13.urdf", '<joint name="r_knee" type="revolute"', '<joint name="r_knee" type="prismatic"')
    expect_error(kid13_copy, "six revolute joints", capsys)


def test_leg_joints_out_of_order(kid13_copy, capsys):
    edit(kid13_copy, 'hip_roll = "l_hip_roll"', 'hip_roll = "l_hip_pitch"')
    edit(kid13_copy, 'hip_pitch = "l_hip_pitch"', 'hip_pitch = "l_hip_roll"')
    expect_error(kid13_copy, "one chain of six revolute joints", capsys)


@pytest.mark.parametrize("field,value", [("length", "0.0"), ("width", "-0.09")])
def test_sole_with_non_positive_size(kid13_copy, capsys, field, value):
    text = kid13_copy.read_text()
    text = re.sub(rf"^{field} = .*$", f"{field} = {value}", text, count=1, flags=re.M)
    kid13_copy.write_text(text)
    expect_error(kid13_copy, rf"legs\.left\.sole\.{field}.*greater than 0", capsys)


def test_asymmetric_robot_is_refused(kid13_copy, capsys):
    urdf = kid13_copy.parent / "kid13.urdf"
    text = urdf.read_text()
    # tilt the right hip-roll axis: no longer the mirror image of the left one
    i = text.index('<joint name="r_hip_roll"')
    j = text.index("<axis", i)
    k = text.index("/>", j)
    urdf.write_text(text[:j] + '<axis xyz="1 0 0.2"' + text[k:])
    expect_error(kid13_copy, "not mirror images", capsys)
