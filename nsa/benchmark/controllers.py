"""A benchmark's labelled controllers, `[controllers.LABEL]`: each one's type and gains, kept
apart from how it is run (how the runner limits its commands) and from where it came from
(the gain sweep that expanded it), so that a controller is built from its gains alone.

A gain given as {min, max, num} expands into one labelled entry per value, labelled
`LABEL_GAINVALUE` (e.g. `nsa_kN2.1`), each remembering in `swept` what it was swept from;
results group by any swept name (`python -m nsa.report DIR --by`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from nsa.benchmark.grid import Grid, component
from nsa.control import BaseController, controller_class
from nsa.control.limits import LIMITING
from nsa.core.errors import ControllerError, SpecError, check_keys

# The keys of a [controllers.LABEL] table that are not gains.
TYPE, LIMITING_KEY, SWEEP = "type", "limiting", "sweep"


@dataclass(frozen=True)
class ControllerEntry:
    """One labelled controller: `gains` for its constructor; `type`, a registered name or
    a plug-in's import path (None: the label names it); `limiting`, how the runner brings
    its commands into the actuators' ranges (one of LIMITING; None: "scale"); `swept`,
    {"of": LABEL, GAIN: value, ...} where a gain sweep made it."""

    gains: dict = field(default_factory=dict)
    type: str | None = None
    limiting: str | None = None
    swept: dict | None = None

    def __post_init__(self):
        if self.limiting is not None and self.limiting not in LIMITING:
            raise ControllerError(
                f"limiting must be one of {', '.join(LIMITING)}, got {self.limiting!r}"
            )

    @classmethod
    def parse(cls, label: str, settings: dict) -> ControllerEntry:
        """The entry of a [controllers.LABEL] table (or of its summary.json form)."""
        if not isinstance(settings, dict):
            raise ControllerError(f"controller {label}: expected a table, got {settings!r}")
        gains = dict(settings)
        try:
            kind, limiting, swept = (gains.pop(k, None) for k in (TYPE, LIMITING_KEY, SWEEP))
            return cls(gains, kind, limiting, swept)
        except ControllerError as err:
            raise ControllerError(f"controller {label}: {err}") from None

    def kind(self, label: str) -> str:
        """The controller's type: a registered name or an import path."""
        return str(self.type) if self.type is not None else label

    @property
    def limiting_mode(self) -> str:
        return self.limiting if self.limiting is not None else "scale"

    def build(self, label: str) -> BaseController:
        """The controller of these gains; ControllerError names a bad type or gain."""
        try:
            cls = controller_class(self.kind(label))
        except ControllerError as err:
            raise ControllerError(f"controller {label}: {err}") from None
        if dataclasses.is_dataclass(cls):  # a misspelt gain must not fall to its default
            # the table's other keys are valid too: a misspelt `limting` is pointed to them
            names = [f.name for f in dataclasses.fields(cls)] + [TYPE, LIMITING_KEY]
            check_keys(self.gains, names, f"controller {label}", ControllerError)
        try:
            return cls(**self.gains)
        except (TypeError, ValueError) as err:
            raise ControllerError(f"controller {label}: {err}") from None

    def to_json(self) -> dict:
        """The table as a file gives it: the keys given, and nothing else."""
        return {
            **({} if self.type is None else {TYPE: self.type}),
            **self.gains,
            **({} if self.limiting is None else {LIMITING_KEY: self.limiting}),
            **({} if self.swept is None else {SWEEP: self.swept}),
        }


def parse_controllers(tables: dict, source: str) -> dict[str, ControllerEntry]:
    """The labelled entries of a file's [controllers] tables, every gain given as {min,
    max, num} expanded into one entry per combination."""
    if not isinstance(tables, dict):
        raise SpecError(f"{source}: [controllers] must hold [controllers.LABEL] tables")
    out = {}
    for label, settings in tables.items():
        entry = ControllerEntry.parse(label, settings)
        axes = {k: v for k, v in entry.gains.items() if isinstance(v, dict)}
        if not axes:
            out[label] = entry
            continue
        values = {k: component(f"controllers.{label}.{k}", v) for k, v in axes.items()}
        for row in Grid(values).points(tuple(values)):
            swept = dict(zip(values, (float(v) for v in row)))
            name = label + "".join(f"_{k}{v:g}" for k, v in swept.items())
            if name in out or name in tables:
                raise SpecError(f"{source}: swept controller label {name!r} is taken")
            out[name] = dataclasses.replace(
                entry,
                gains={**entry.gains, **swept},
                type=entry.kind(label),  # the original label's type, not the expanded one's
                swept={"of": label, **swept},
            )
    return out
