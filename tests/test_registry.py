"""Registry lookups: registered names, import paths, and the errors of both."""

from __future__ import annotations

import json
import os.path
import textwrap

import pytest

from bayesteach.registry import Registry, import_path, is_import_path


class _Outer:
    class Inner:
        pass


@pytest.fixture
def reg() -> Registry[object]:
    return Registry("widget", {"b": 2, "a": 1})


def test_registered_name(reg: Registry[object]) -> None:
    assert reg["a"] == 1
    assert sorted(reg) == ["a", "b"]
    assert len(reg) == 2


def test_unknown_name_lists_valid_names(reg: Registry[object]) -> None:
    with pytest.raises(KeyError, match=r"unknown widget 'c'; valid: a, b, or an import path") \
            as info:
        reg["c"]
    assert "\n" not in info.value.args[0]


def test_import_path_module_attribute(reg: Registry[object]) -> None:
    assert reg["json:dumps"] is json.dumps
    assert reg["os.path:join"] is os.path.join


def test_import_path_dotted_attribute(reg: Registry[object]) -> None:
    assert reg[f"{__name__}:_Outer.Inner"] is _Outer.Inner
    assert reg["json:JSONDecoder.decode"] is json.JSONDecoder.decode


def test_import_path_is_not_a_member(reg: Registry[object]) -> None:
    # `in`, iteration and get() of a missing name never import anything they were not asked
    assert "json:dumps" not in reg
    assert "json:dumps" not in list(reg)
    assert reg.get("nosuch") is None


def test_missing_module_names_the_module(reg: Registry[object]) -> None:
    with pytest.raises(KeyError) as info:
        reg["nosuch_pkg_xyz.mod:Thing"]
    msg = info.value.args[0]
    assert msg == ("cannot import module 'nosuch_pkg_xyz.mod' (from "
                   "'nosuch_pkg_xyz.mod:Thing'): no module named 'nosuch_pkg_xyz'")


def test_missing_submodule_names_the_submodule(reg: Registry[object]) -> None:
    with pytest.raises(KeyError) as info:
        reg["json.nosuch:X"]
    assert info.value.args[0].endswith(": no module named 'json.nosuch'")


def test_module_that_fails_to_import_says_why(tmp_path, monkeypatch,
                                               reg: Registry[object]) -> None:
    (tmp_path / "broken_plugin_mod.py").write_text(textwrap.dedent("""
        import nosuch_dependency_xyz
    """))
    (tmp_path / "raising_plugin_mod.py").write_text('raise RuntimeError("bad\\nconfig")\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(KeyError) as info:
        reg["broken_plugin_mod:X"]
    assert info.value.args[0] == (
        "cannot import module 'broken_plugin_mod' (from 'broken_plugin_mod:X'): "
        "ModuleNotFoundError: No module named 'nosuch_dependency_xyz'")
    with pytest.raises(KeyError) as info:
        reg["raising_plugin_mod:X"]
    assert info.value.args[0].endswith("RuntimeError: bad config")   # one line


def test_missing_attribute_names_attribute_and_module(reg: Registry[object]) -> None:
    with pytest.raises(KeyError) as info:
        reg["json:nosuch"]
    assert info.value.args[0] == "module 'json' has no attribute 'nosuch' ('nosuch' not found " \
                                 "in json)"
    with pytest.raises(KeyError) as info:
        reg["json:JSONDecoder.nosuch"]
    assert info.value.args[0] == ("module 'json' has no attribute 'JSONDecoder.nosuch' "
                                  "('nosuch' not found in json.JSONDecoder)")


@pytest.mark.parametrize("path", ["json:", ":dumps", "json:dumps.", "json:1x", "a..b:X",
                                  "json:du mps"])
def test_malformed_path(path: str, reg: Registry[object]) -> None:
    with pytest.raises(KeyError, match="bad import path .*expected package.module:Name"):
        reg[path]


def test_import_path_function() -> None:
    assert is_import_path("a.b:C") and not is_import_path("shaping")
    assert import_path("json:loads") is json.loads


def test_project_registries_accept_import_paths() -> None:
    from bayesteach.inference import ENGINES
    from bayesteach.models import MODELS, Woodward2009
    from bayesteach.teaching import SELECTORS, TEACHERS
    from bayesteach.teaching.teachers import ShapingTeacher

    assert MODELS["bayesteach.models:Woodward2009"] is Woodward2009
    assert TEACHERS["bayesteach.teaching.teachers:ShapingTeacher"] is ShapingTeacher
    assert ENGINES["bayesteach.inference:ENGINES"] is ENGINES   # anything importable
    assert SELECTORS["bayesteach.teaching.actions:SampleSelector"] is SELECTORS["sample"]
