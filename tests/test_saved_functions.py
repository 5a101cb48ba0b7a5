"""Functions kept on disk (``unigait.codegen.saved_function``): loaded as built, keyed by what
they depend on, and built again where the file is bad or the cache cannot be written."""

from __future__ import annotations

import casadi as ca

from unigait.codegen import cache_dir, saved_function
from unigait.model.model import SymbolicModel
from unigait.problem.nodes import NodeFunctions


def _builder(built: list[str], scale: float):
    def build():
        built.append("built")
        x = ca.SX.sym("x", 3)
        return ca.Function("sv", [x], [scale * ca.sin(x) * x[0]])
    return build


def test_a_saved_function_is_loaded_as_it_was_built(tmp_path, monkeypatch):
    monkeypatch.setenv("UNIGAIT_CACHE", str(tmp_path))
    built: list[str] = []
    a = saved_function("sv", b"one", _builder(built, 2.0))
    b = saved_function("sv", b"one", _builder(built, 2.0))
    assert built == ["built"]  # the second came from the file
    assert b.serialize() == a.serialize() and b.name() == "sv"
    assert float(b([0.3, 0.2, 0.1])[0]) == float(a([0.3, 0.2, 0.1])[0])
    # another identity is another file: its own function, not the first one's
    c = saved_function("sv", b"two", _builder(built, 3.0))
    assert built == ["built", "built"]
    assert abs(float(c([0.3, 0.2, 0.1])[0]) - 1.5 * float(a([0.3, 0.2, 0.1])[0])) < 1e-15
    files = sorted(p.name for p in (cache_dir() / "functions").iterdir())
    assert len(files) == 2 and all(f.startswith("sv_") and f.endswith(".casadi") for f in files)


def test_a_bad_file_is_built_again_and_an_unwritable_cache_only_builds(tmp_path, monkeypatch):
    monkeypatch.setenv("UNIGAIT_CACHE", str(tmp_path))
    built: list[str] = []
    saved_function("sv", b"one", _builder(built, 2.0))
    (path,) = (cache_dir() / "functions").iterdir()
    path.write_text("not a function")
    f = saved_function("sv", b"one", _builder(built, 2.0))
    assert built == ["built", "built"] and f.name() == "sv"
    assert saved_function("sv", b"one", _builder(built, 2.0)).serialize() == f.serialize()  # rewritten
    assert built == ["built", "built"]
    blocked = tmp_path / "file"
    blocked.write_text("")
    monkeypatch.setenv("UNIGAIT_CACHE", str(blocked))  # a file where the directory would go
    g = saved_function("sv", b"one", _builder(built, 2.0))
    assert built == ["built", "built", "built"] and g.serialize() == f.serialize()


def test_node_functions_from_the_cache_are_the_built_ones(kid13, tmp_path, monkeypatch):
    """A robot's node functions loaded in a later process (here: a later NodeFunctions) are the
    functions built from its model, to the serialised bit; another robot's are not shared."""
    monkeypatch.setenv("UNIGAIT_CACHE", str(tmp_path))
    first = NodeFunctions(SymbolicModel(kid13))
    built = {"core": first.node_core("left", "right"), "motion": first.motion_core("right")}
    # the node function and its core, the motion functions of both anchors and the right one's core
    assert len(list((tmp_path / "functions").iterdir())) == 5
    later = NodeFunctions(SymbolicModel(kid13))
    assert later.node_core("left", "right").serialize() == built["core"].serialize()
    assert later.motion_core("right").serialize() == built["motion"].serialize()
    assert len(list((tmp_path / "functions").iterdir())) == 5  # loaded, nothing new written
    other = SymbolicModel(kid13)
    other.__dict__["fingerprint"] = b"another robot"
    NodeFunctions(other).node_core("left", "right")
    assert len(list((tmp_path / "functions").iterdir())) == 7


def test_a_function_saved_by_other_sources_is_replaced(tmp_path, monkeypatch):
    """Another source digest (an edit of unigait) is another key: the function is built again,
    and its file replaces the one the older sources saved."""
    import unigait.codegen as cg

    monkeypatch.setenv("UNIGAIT_CACHE", str(tmp_path))
    built: list[str] = []
    saved_function("sv", b"one", _builder(built, 2.0))
    saved_function("sv", b"two", _builder(built, 2.0))
    before = sorted(p.name for p in (tmp_path / "functions").iterdir())
    monkeypatch.setattr(cg, "source_digest", lambda: b"edited")
    saved_function("sv", b"one", _builder(built, 2.0))
    after = sorted(p.name for p in (tmp_path / "functions").iterdir())
    assert built == ["built"] * 3 and len(after) == 2
    assert len(set(before) & set(after)) == 1  # "two"'s file stayed, "one"'s old one went
