"""Import MuJoCo whatever MUJOCO_GL says: simulating never needs OpenGL, only rendering does.

`import mujoco` (4.0) also imports its OpenGL renderer, which raises when MUJOCO_GL names
no back end (RuntimeError) or one whose library is missing (osmesa without libOSMesa:
AttributeError from PyOpenGL). Then not even a sweep could run. `import_mujoco` retries
with OpenGL disabled and keeps the reason, so that a renderer can say why it cannot start.
"""

from __future__ import annotations

import os
import types

# What to suggest when no context starts: headless first, then software, then a display.
BACKENDS = ("egl", "osmesa", "glfw")

_failure: str | None = None  # why the requested back end did not load, if it did not


def import_mujoco() -> types.ModuleType:
    """The mujoco module, imported with OpenGL disabled if the requested back end fails."""
    global _failure
    # Headless by default: mujoco reads MUJOCO_GL once, at its import, which this is.
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco
        import mujoco.batch  # noqa: F401 (the batched simulator every sweep uses)
    except Exception as err:  # anything the GL back end raised while mujoco imported it
        wanted = os.environ.get("MUJOCO_GL")
        os.environ["MUJOCO_GL"] = "disable"
        try:
            import mujoco
            import mujoco.batch  # noqa: F401
        finally:  # child processes see what the user set
            os.environ["MUJOCO_GL"] = wanted
        _failure = f"MUJOCO_GL={wanted!r} did not load: {type(err).__name__}: {err}"
    return mujoco


def failure() -> str | None:
    """Why the requested OpenGL back end could not be loaded; None if it loaded."""
    return _failure


def advice() -> str:
    return (
        "set MUJOCO_GL to one of "
        + ", ".join(BACKENDS)
        + " (egl: headless, GPU or Mesa; osmesa: software, needs libOSMesa; "
        "glfw: needs a display)"
    )
