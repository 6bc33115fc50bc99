"""The benchmark systems, by name; a system outside the package by its import path."""

from __future__ import annotations

import importlib

from nsa.errors import UnknownSystem
from nsa.systems.base import Measure, Observation, OneData, System
from nsa.systems.floating_arm import FloatingArm
from nsa.systems.tailed_robot import TailedRobot
from nsa.systems.underwater_heave import UnderwaterHeave
from nsa.systems.underwater_vehicle import UnderwaterVehicle
from nsa.systems.unicycle import Unicycle

SYSTEMS: dict[str, type[System]] = {
    cls.name: cls
    for cls in (Unicycle, TailedRobot, UnderwaterVehicle, UnderwaterHeave, FloatingArm)
}


def get_system(name: str) -> type[System]:
    """The system registered under `name`, or the System subclass at the import path
    `package.module:Class`; UnknownSystem lists the known ones."""
    if ":" in name:
        module, _, attr = name.partition(":")
        try:
            cls = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as err:
            raise UnknownSystem(f"cannot load system {name!r}: {err}") from None
        if not (isinstance(cls, type) and issubclass(cls, System)):
            raise UnknownSystem(f"{name!r} is not a subclass of nsa.systems.System")
        return cls
    try:
        return SYSTEMS[name]
    except KeyError:
        raise UnknownSystem(
            f"unknown system {name!r}; known systems: {', '.join(sorted(SYSTEMS))} "
            "(or a plug-in as package.module:Class)"
        ) from None


def system_ref(system: type[System] | System) -> str:
    """What `get_system` takes back: the registered name, or a plug-in's import path."""
    cls = system if isinstance(system, type) else type(system)
    if SYSTEMS.get(cls.name) is cls:
        return cls.name
    return f"{cls.__module__}:{cls.__qualname__}"


__all__ = ["Measure", "Observation", "System", "SYSTEMS", "get_system", "OneData", "system_ref"]
