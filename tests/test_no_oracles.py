"""No controller or inner loop reads what no sensor measures: the simulator's forces.

Every read of a force field of MuJoCo's data (qfrc_*, cfrc_*, actuator_force, efc_*, the
accelerations) in the package is listed here with the one function allowed to make it,
and why; any other is a failure. docs/method.md lists what each controller reads and
which sensor stands for it."""

import ast
import re
from pathlib import Path

import nsa

PACKAGE = Path(nsa.__file__).parent
FORCE_FIELD = re.compile(r"^(qfrc_\w+|cfrc_\w+|actuator_force|efc_\w+|qacc\w*|cacc)$")
ALLOWED = {
    # the plant: writes the hull's hydrodynamic forces for the coming step
    ("systems/underwater_vehicle.py", "before_step"): "qfrc_applied",
    # the runner's measures (effort, saturation), after the command is given
    ("run/rollout.py", "_closed_loop"): "actuator_force",
    # a model check: the servos' loop gain, probed on a scratch MjData
    ("systems/actuators.py", "servo_gains"): "actuator_force",
}


def force_reads(source: str) -> list[tuple[str, str]]:
    """(enclosing function, field) of every attribute access to a force field."""
    found = []

    def visit(node, function):
        for child in ast.iter_child_nodes(node):
            name = function
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                name = child.name
            if isinstance(child, ast.Attribute) and FORCE_FIELD.match(child.attr):
                found.append((function, child.attr))
            if isinstance(child, ast.Constant) and isinstance(child.value, str):
                if FORCE_FIELD.match(child.value):  # getattr(sim, "qfrc_...") or bind
                    found.append((function, child.value))
            visit(child, name)

    visit(ast.parse(source), "<module>")
    return found


def test_no_force_field_is_read_outside_the_plant_the_measures_and_the_model_checks():
    seen = set()
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        for function, field in force_reads(path.read_text()):
            assert ALLOWED.get((rel, function)) == field, (
                f"{rel}: {function} reads {field}, which no sensor measures"
            )
            seen.add((rel, function))
    assert seen == set(ALLOWED)  # every allowance is still used: none is stale


def test_the_scan_finds_a_hidden_read():
    """The scan sees attribute reads, reads by name, and nested functions."""
    source = (
        "def actuator_map(self, sim):\n"
        "    def inner():\n"
        "        return getattr(sim, 'qfrc_fluid')\n"
        "    return sim.data.cfrc_ext, inner()\n"
    )
    assert sorted(force_reads(source)) == [("actuator_map", "cfrc_ext"), ("inner", "qfrc_fluid")]
