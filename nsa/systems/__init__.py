"""The benchmark systems: registered by name through the entry-point group `nsa.systems`
(nsa.core.registry), or a system outside any package by its import path."""

from __future__ import annotations

from nsa.core.errors import UnknownSystem
from nsa.core.registry import Registry
from nsa.systems.base import Drawing, Measure, Observation, OneData, System
from nsa.systems.floating_arm import FloatingArm
from nsa.systems.tailed_robot import TailedRobot
from nsa.systems.underwater_heave import UnderwaterHeave
from nsa.systems.underwater_vehicle import UnderwaterVehicle
from nsa.systems.unicycle import Unicycle

REGISTRY = Registry("nsa.systems", System, "nsa.systems.System", "system", UnknownSystem)


def system_names() -> list[str]:
    """The registered systems' names (entry-point group `nsa.systems`, this package's five
    included), sorted, without importing them."""
    return REGISTRY.names()


def get_system(name: str) -> type[System]:
    """The system registered under `name`, or the System subclass at the import path
    `package.module:Class`; UnknownSystem, in one line, says why not."""
    return REGISTRY.load(name)


def system_ref(system: type[System] | System) -> str:
    """What `get_system` takes back: the registered name, or a plug-in's import path."""
    return REGISTRY.reference(system if isinstance(system, type) else type(system))


__all__ = [
    "Drawing",
    "FloatingArm",
    "Measure",
    "Observation",
    "OneData",
    "System",
    "TailedRobot",
    "UnderwaterHeave",
    "UnderwaterVehicle",
    "Unicycle",
    "get_system",
    "system_names",
    "system_ref",
]
