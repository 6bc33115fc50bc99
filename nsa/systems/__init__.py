"""The benchmark systems, by name."""

from nsa.systems.base import Measure, Observation, System, single
from nsa.systems.unicycle import Unicycle

SYSTEMS: dict[str, type[System]] = {cls.name: cls for cls in (Unicycle,)}


def get_system(name: str) -> type[System]:
    """The system class registered under `name`; a ValueError lists the known ones."""
    try:
        return SYSTEMS[name]
    except KeyError:
        raise ValueError(
            f"unknown system {name!r}; known systems: {', '.join(sorted(SYSTEMS))}"
        ) from None


__all__ = ["Measure", "Observation", "System", "SYSTEMS", "get_system", "single"]
