"""A benchmark's labelled controllers (nsa.benchmark.controllers): the gains kept apart from
how the runner limits the commands and from the sweep that made an entry, and the file's
table given back as it was."""

import pytest

from nsa.benchmark.controllers import ControllerEntry, parse_controllers
from nsa.control import NSA
from nsa.core.errors import ControllerError, SpecError

TABLES = {
    "ikc": {"K": [1.0, 1.0, 1.0], "kK": 0.35},
    "nsa_clip": {"type": "nsa", "K": [1.0, 1.0, 1.0], "kN": 2.1, "limiting": "clip"},
    "nsa": {"K": [1.0, 1.0, 1.0], "kN": {"min": 1.0, "max": 2.0, "num": 2}},
}


def test_gains_limiting_and_sweep_are_apart_and_the_table_comes_back():
    entries = parse_controllers(TABLES, "test")
    assert list(entries) == ["ikc", "nsa_clip", "nsa_kN1", "nsa_kN2"]
    clip = entries["nsa_clip"]
    assert clip.gains == {"K": [1.0, 1.0, 1.0], "kN": 2.1}  # no runner's key among them
    assert clip.kind("nsa_clip") == "nsa" and clip.limiting_mode == "clip"
    assert entries["ikc"].kind("ikc") == "ikc" and entries["ikc"].limiting_mode == "scale"
    swept = entries["nsa_kN2"]
    assert swept.gains["kN"] == 2.0 and swept.swept == {"of": "nsa", "kN": 2.0}
    assert isinstance(swept.build("nsa_kN2"), NSA)  # built from the gains alone
    # the file's tables, as given (the swept ones as summary.json keeps them)
    assert entries["ikc"].to_json() == TABLES["ikc"] and clip.to_json() == TABLES["nsa_clip"]
    again = parse_controllers({k: v.to_json() for k, v in entries.items()}, "summary")
    assert again == entries


@pytest.mark.parametrize(
    "tables, error, needle",
    [
        (
            {"nsa": {"limiting": "squash"}},
            ControllerError,
            "controller nsa: limiting must be one of",
        ),
        ({"nsa": 3}, ControllerError, "controller nsa: expected a table"),
        ({"nsa": {"kN": {"min": 1, "max": 2}}}, SpecError, "needs min, max and num"),
        ({"nsa": {"kN": {"min": 1, "max": 2, "num": 2}}, "nsa_kN1": {}}, SpecError, "is taken"),
    ],
)
def test_a_bad_table_is_refused(tables, error, needle):
    with pytest.raises(error, match=needle):
        parse_controllers(tables, "test")


def test_an_entry_made_in_code_is_checked_too():
    with pytest.raises(ControllerError, match="limiting must be one of"):
        ControllerEntry({"K": [1.0]}, limiting="squash")
    with pytest.raises(ControllerError, match="controller x: .*unknown key 'kn'"):
        ControllerEntry({"K": [1.0, 1.0, 1.0], "kn": 2.0}, type="nsa").build("x")
