"""Systems and controllers by name through entry points (nsa.core.registry): what a package's
registration can get wrong is refused in one line, where it is used, and the rest runs."""

import textwrap

import pytest
from conftest import run_bench

from nsa.control import controller_class, controller_names
from nsa.core.errors import ControllerError, UnknownSystem
from nsa.systems import Unicycle, get_system, system_names, system_ref

PLUGINS = """
from nsa.systems import Unicycle


class Misnamed(Unicycle):
    name = "not_what_it_is_registered_as"


class Wheel(Unicycle):
    name = "wheel"


class OtherWheel(Unicycle):
    name = "wheel"
"""


def distribution(root, name, entries):
    """An installed distribution's metadata as pip writes it: `entries` {group: {name:
    value}} in its entry_points.txt."""
    info = root / f"{name}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "".join(
            f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in items.items())
            for group, items in entries.items()
        )
    )


@pytest.fixture
def site(tmp_path, monkeypatch):
    (tmp_path / "reg_plugins.py").write_text(PLUGINS)
    (tmp_path / "reg_broken.py").write_text("raise RuntimeError('no licence file')\n")
    distribution(
        tmp_path,
        "reg_one",
        {
            "nsa.systems": {
                "misnamed": "reg_plugins:Misnamed",
                "wheel": "reg_plugins:Wheel",
                "broken": "reg_broken:System",
            },
            "nsa.controllers": {"broken_law": "reg_broken:Law"},
        },
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def test_a_registered_system_is_found_by_name_and_named_back(site):
    assert {"wheel", "misnamed", "broken", "unicycle"} <= set(system_names())
    wheel = get_system("wheel")
    assert wheel.__name__ == "Wheel" and system_ref(wheel) == "wheel"
    assert system_ref(Unicycle) == "unicycle"
    # a class that is not the one registered under its name goes by its import path
    other = get_system("reg_plugins:OtherWheel")
    assert system_ref(other) == "reg_plugins:OtherWheel"


def test_a_class_registered_under_another_name_is_refused(site):
    with pytest.raises(UnknownSystem, match="registered to reg_plugins:Misnamed, whose name is"):
        get_system("misnamed")


def test_a_broken_plugin_fails_where_it_is_used_and_nowhere_else(site):
    with pytest.raises(UnknownSystem, match="cannot load system 'reg_broken:System': "
                       "RuntimeError: no licence file"):  # fmt: skip
        get_system("broken")
    with pytest.raises(ControllerError, match="RuntimeError: no licence file"):
        controller_class("broken_law")
    assert get_system("unicycle") is Unicycle and "broken_law" in controller_names()


def test_one_name_registered_to_two_classes_is_refused(site):
    distribution(site, "reg_two", {"nsa.systems": {"wheel": "reg_plugins:OtherWheel"}})
    with pytest.raises(UnknownSystem, match="'wheel' is registered twice"):
        get_system("wheel")


def test_an_unknown_name_lists_the_registered_ones():
    with pytest.raises(UnknownSystem, match="unknown system 'unicylce'; known: floating_arm, "):
        get_system("unicylce")
    with pytest.raises(ControllerError, match="unknown controller 'pdi'; known: aicardi, "):
        controller_class("pdi")


def test_the_command_line_says_a_broken_plugin_in_one_line(site):
    proc = run_bench("broken", "--grid", path=[site], timeout=120)
    assert proc.returncode == 2
    message = textwrap.dedent(proc.stderr).strip()
    assert "no licence file" in message and len(message.splitlines()) == 1, proc.stderr
