"""Plug-ins by name: the classes that installed packages register under an entry-point
group (`nsa.systems`, `nsa.controllers`), this package's own included, and any class by its
import path `package.module:Class`.

Registered names are listed without importing anything; a class is imported when it is
asked for, so that one broken plug-in fails only where it is used, in one line.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points

from nsa.core.errors import BenchmarkError


@dataclass(frozen=True)
class Registry:
    """The subclasses of `base` (spelt `base_path` in messages) registered under the
    entry-point `group`, each under its `name`; `error` reports a `kind` that cannot be
    had."""

    group: str
    base: type
    base_path: str
    kind: str
    error: type[BenchmarkError]

    def _entries(self) -> dict[str, EntryPoint]:
        # The same name registered twice to one class (a package found twice on the path)
        # is one entry; to two classes, an error.
        found: dict[str, EntryPoint] = {}
        for ep in entry_points(group=self.group):
            if ep.name in found and found[ep.name].value != ep.value:
                raise self.error(
                    f"{self.group}: {ep.name!r} is registered twice, as "
                    f"{found[ep.name].value} and as {ep.value}"
                )
            found[ep.name] = ep
        return found

    def names(self) -> list[str]:
        """The registered names, sorted, without importing their modules."""
        return sorted(self._entries())

    def load(self, ref: str) -> type:
        """The class registered as `ref`, or at the import path `ref`
        (package.module:Class). A registered class must carry the name it is registered
        under, which its results are filed by."""
        if ":" in ref:
            return self._imported(ref)
        entries = self._entries()
        if ref not in entries:
            raise self.error(
                f"unknown {self.kind} {ref!r}; known: {', '.join(sorted(entries))} "
                "(or a plug-in as package.module:Class)"
            )
        cls = self._imported(entries[ref].value)
        if cls.name != ref:
            raise self.error(
                f"{self.group}: {ref!r} is registered to {entries[ref].value}, "
                f"whose name is {cls.name!r}"
            )
        return cls

    def reference(self, cls: type) -> str:
        """What `load` takes back for `cls`: its registered name where it is the class
        registered under that name, otherwise its import path."""
        path = f"{cls.__module__}:{cls.__qualname__}"
        entry = self._entries().get(getattr(cls, "name", None))
        return cls.name if entry is not None and entry.value == path else path

    def _imported(self, path: str) -> type:
        module, _, attr = path.partition(":")
        try:
            cls = getattr(importlib.import_module(module), attr)
        except Exception as err:  # ImportError, AttributeError, or whatever the module raises
            reason = " ".join(str(err).split())
            raise self.error(
                f"cannot load {self.kind} {path!r}: {type(err).__name__}: {reason}"
            ) from None
        if not (isinstance(cls, type) and issubclass(cls, self.base)):
            raise self.error(f"{path!r} is not a subclass of {self.base_path}")
        return cls
